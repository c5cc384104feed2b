"""``symcal report``: one self-contained HTML page of a calibration."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ._common import EXIT_OK
from ._paths import FileRoles


def _json(path, what: str, need: tuple) -> dict:
    from .._io import read_json

    data = read_json(path, what)
    if not isinstance(data, dict) or any(k not in data for k in need):
        missing = next((k for k in need if not isinstance(data, dict) or k not in data), "")
        raise InputError(f"{path}: not {what} (no {missing!r})")
    return data


def _evaluation_json(path) -> dict:
    """``evaluate --json`` of contact rows (``consistency_rms_mm``) or of tracker rows
    (``rms_mm`` and ``per_station``)."""
    from .._io import read_json

    data = read_json(path, "a symcal evaluate JSON")
    if isinstance(data, dict) and ("consistency_rms_mm" in data
                                   or {"rms_mm", "per_station"} <= set(data)):
        return data
    raise InputError(f"{path}: not a symcal evaluate JSON (evaluate --json): no "
                     "'consistency_rms_mm' (contact rows) or 'rms_mm' (tracker rows)")


def _verify_json(path) -> dict:
    v = _json(path, "a symcal verify JSON (verify --json)", ("before", "after"))
    for side in ("before", "after"):
        if not isinstance(v[side], dict) or not {"gauge", "configuration"} <= set(v[side]):
            raise InputError(f"{path}: {side!r} has no gauge and configuration figures: not a "
                             "symcal verify JSON")
    return v


def cmd_report(args) -> int:
    from ..fit.result import result_from_json
    from ..report.page import Inputs, write_report

    out = Path(args.out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--out {out}: the report is an HTML page; name it .html")
    from ..fit.belongs import check_campaign, check_evaluation, model_of_result

    result = result_from_json(args.result)
    model = campaign = None
    if args.model:
        from ..kinematics.model_toml import load_model
        model = model_of_result(result, load_model(args.model), args.result, args.model)
    if args.data:
        if model is None:
            raise InputError("--data needs --model (the residuals are computed on the model)")
        from ..measurements.campaign_csv import campaign_from_csv
        campaign = campaign_from_csv(args.data, n_joints=model.n_joints)
        check_campaign(result, campaign, args.result, args.data)
    from ._belongs import check_plan, check_verify

    verify = _verify_json(args.verify) if args.verify else None
    if verify is not None:
        check_verify(verify, args.result, args.verify)
    evaluate = [(Path(p).name, _evaluation_json(p)) for p in args.evaluate or []]
    for p, (_, e) in zip(args.evaluate or [], evaluate):
        check_evaluation(result, e, args.result, p)
    plan = _json(args.plan, "a symcal plan report (plan --report)", ("criterion",)) \
        if args.plan else None
    if plan is not None:
        check_plan(plan, result, args.result, args.plan)
    size = write_report(Inputs(result, args.result, model, campaign, args.data, args.model,
                               verify, evaluate, plan, " ".join(args.argv)), out)
    print(f"verdict: {result.verdict}: {result.verdict_reason}")
    print(f"wrote {out} ({size / 1e6:.2f} MB, one self-contained page)")
    return EXIT_OK


def add_parsers(sub) -> None:
    """The ``report`` subcommand."""
    s = sub.add_parser("report", help="one self-contained HTML page of a calibration: verdict, "
                                      "data, parameters, identifiability, accuracy, provenance",
                       description="The calibration report: one HTML file with every figure "
                       "embedded and no network reference (it opens offline and prints on A4 "
                       "or Letter). Its first line and title are the verdict.",
                       epilog="example: symcal report --result result.json --model tx60 "
                       "--data campaign.csv --verify verify.json --out report.html")
    s.add_argument("--result", required=True, help="result JSON of symcal solve")
    s.add_argument("--model", help="the nominal model the result was solved on (TOML or a "
                                   "built-in name): residuals, names of directions, predicted "
                                   "accuracy")
    s.add_argument("--data", help="the campaign CSV the result was solved on (needs --model)")
    s.add_argument("--verify", metavar="VERIFY.json", help="symcal verify --json output")
    s.add_argument("--evaluate", metavar="EVAL.json", nargs="+",
                   help="symcal evaluate --json output(s): held-out figures")
    s.add_argument("--plan", metavar="PLAN.json", help="symcal plan --report output")
    s.add_argument("--out", required=True, help="the HTML page to write")
    s.set_defaults(func=cmd_report,
                   files=FileRoles(inputs=("result", "model", "data", "verify", "evaluate",
                                           "plan"), outputs=("out",)))
