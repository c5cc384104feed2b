"""``symcal verify``: the paper's two verification protocols, in simulation or on the robot."""

from __future__ import annotations

import json

from ..errors import InputError
from ._belongs import result_record
from ._common import EXIT_OK, _warn
from ._paths import FileRoles
from ._report import _verify, format_verification

def cmd_verify(args) -> int:
    from ..kinematics.model_toml import load_model
    from ..fit.result import result_from_json
    from ..use.verify import VerifySettings

    if args.measured:
        from ..use.verify_plan import statistics_from_measured
        made_for = _measured_for(args)  # refused first when the plan is of another result
        stats = statistics_from_measured(args.measured, base_frame=args.base_frame)
        if not {"nominal", "calibrated"} <= set(stats):
            raise InputError(f"{args.measured}: needs the rows of both models (nominal and "
                             "calibrated) as written by --plan-moves")
        before, after = stats["nominal"], stats["calibrated"]
        print(format_verification(before, after))
        _write_verify(args, before, after, made_for)
        return EXIT_OK
    model = load_model(args.model)
    if not args.result:
        raise InputError("give --result RESULT.json (or --measured FILE)")
    from ..fit.belongs import check_truth, check_truth_campaign, model_of_result

    result = result_from_json(args.result)
    model = model_of_result(result, model, args.result, args.model)  # with its terms
    if not result.success:
        _warn(f"{args.result} did not converge (status {result.status}); verifying it anyway")
    settings = VerifySettings(n_moves=args.moves, n_poses=args.n_poses, seed=args.seed,
                              box=_verify_box(args.box, model))
    if args.plan_moves:
        from .._io import file_sha256
        from ..use.verify_plan import write_plan
        if args.cycles < 1:
            raise InputError(f"--cycles {args.cycles}: must be 1 or more")
        calibrated = model.with_deviations(result.deviations())
        counts = write_plan(args.plan_moves, model, {"nominal": model.nominal_vector(),
                                                      "calibrated": calibrated.nominal_vector()},
                            settings, comments=[f"symcal verify plan for {model.name}, result "
                                                f"{args.result}, seed {args.seed}, "
                                                f"{args.cycles} cycle(s)",
                                                f"result sha256 {file_sha256(args.result)}"],
                        cycles=args.cycles)
        print(f"wrote {args.plan_moves}: " + "; ".join(
            f"{k}: {v['moves']} gauge moves, {v['poses']} poses" for k, v in counts.items())
              + (f", each {args.cycles} times" if args.cycles > 1 else ""))
        return EXIT_OK
    if not args.truth:
        raise InputError("give --truth TRUTH.json (simulation), --plan-moves FILE (a program "
                         "for the real robot) or --measured FILE (its readings)")
    from ..sim.truth import truth_from_json
    truth = truth_from_json(args.truth)
    check_truth(model, truth, args.model, args.truth)
    check_truth_campaign(result, truth, args.result, args.truth)
    before, after = _verify(model, result.deviations(), truth.deviations, settings)
    print(format_verification(before, after))
    _write_verify(args, before, after, result_record(args.result))
    return EXIT_OK


def _verify_box(text, model):
    """``--box``: the paper's TX60 cell for a 6R spherical-wrist arm, ``auto`` (the middle
    half of the model's reachable workspace) for any other, or six numbers [mm]."""
    from ..kinematics.ik import closed_form_problem
    from ..use.verify import VerifySettings

    if text is None:
        return None if closed_form_problem(model) else VerifySettings().box
    if text.strip().lower() == "auto":
        return None
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 6 or v[0] >= v[1] or v[2] >= v[3] or v[4] >= v[5]:
        raise InputError(f"--box {text!r}: expected auto or XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX [mm] "
                         "with each minimum below its maximum")
    return ((v[0], v[1]), (v[2], v[3]), (v[4], v[5]))


def _measured_for(args) -> dict | None:
    """The result a measured plan was made for (its header's ``result sha256``), checked
    against ``--result`` when given: refused, naming both files, when another."""
    import re

    from .._io import file_sha256

    with open(args.measured, encoding="utf-8", errors="replace") as fh:
        head = [line for line in fh if line.startswith("#")]
    said = next((m for line in head if (m := re.match(r"#\s*result sha256 ([0-9a-f]{64})", line))),
                None)
    named = next((m.group(1) for line in head
                  if (m := re.search(r"verify plan for .*, result (.+), seed", line))), None)
    if args.result is None:
        return result_record(named, said.group(1)) if said else None
    if said and said.group(1) != file_sha256(args.result):
        raise InputError(f"{args.measured} is the plan of another result ({named}) than "
                         f"{args.result}: measure the plan of --plan-moves with this result")
    return result_record(args.result)


def _write_verify(args, before, after, result=None):
    from .._io import atomic_write

    if args.json:
        with atomic_write(args.json) as fh:
            json.dump({"before": before, "after": after,
                       **({"result": result} if result else {})}, fh, indent=2)
    if args.plot:
        from ..plots import verify_figure
        verify_figure(before, after, args.plot)
    written = [p for p in (args.json, args.plot) if p]
    if written:
        print("wrote " + " and ".join(written))


def add_parsers(sub) -> None:
    """The ``verify`` subcommand."""
    s = sub.add_parser("verify", help="the paper's verification protocols: in simulation, or "
                                      "planned for and measured on the real robot")
    s.add_argument("--model", default="tx60")
    s.add_argument("--result")
    s.add_argument("--truth", help="truth JSON (simulation)")
    s.add_argument("--plan-moves", metavar="PLAN.csv",
                   help="write the gauge moves and configuration test as joint targets to run")
    s.add_argument("--measured", metavar="PLAN.csv",
                   help="the plan with the readings filled in: compute the figures from them")
    s.add_argument("--cycles", type=int, default=1,
                   help="with --plan-moves: repeat every move and pose this many times (ISO "
                        "9283's cycles, for the repeatabilities RD and RP; default 1)")
    s.add_argument("--base-frame", action="store_true",
                   help="with --measured: the readings are in the robot's base frame, so ISO "
                        "9283's pose accuracy AP can be computed")
    s.add_argument("--moves", type=int, default=50)
    s.add_argument("--n-poses", type=int, default=10)
    s.add_argument("--seed", type=int, default=12345)
    s.add_argument("--box", metavar="auto|XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX",
                   help="where the moves and test poses go [mm, base frame]; default: the "
                        "paper's cell for a 6R spherical-wrist arm, auto (the middle half of "
                        "the reachable workspace) for any other")
    s.add_argument("--json", help="write the figures as JSON here")
    s.add_argument("--plot", help="write before/after errors as a PNG here")
    s.set_defaults(func=cmd_verify,
                    files=FileRoles(inputs=("model", "result", "truth", "measured"),
                                    outputs=("plan_moves", "json"),
                                    plots=("plot",)))
