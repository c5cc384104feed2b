"""What every ``symcal`` command module shares: exit codes, warnings, number lists, the
calibrated model of ``--calibrated``/``--result``, and the help texts.

Every command module imports from here and never from another command module, so
the command line has no import circle (``cli`` assembles the parser from each
group's ``add_parsers``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_INPUT = 0, 1, 2


def _floats(text: str, what: str) -> tuple:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise InputError(f"{what}: expected at least one number")
    return values


def _warn(msg: str) -> None:
    print(f"symcal: warning: {msg}", file=sys.stderr)



def _calibrated(args, nominal):
    """The calibrated model from --calibrated or --result (refusing unconverged results)."""
    from ..use.compensate import check_compatible
    from ..kinematics.model_toml import load_model
    from ..fit.result import result_from_json

    if args.calibrated is not None and args.result is not None:
        raise InputError("give --calibrated CAL.toml or --result RESULT.json, not both")
    if args.calibrated is None and args.result is None:
        raise InputError("give --calibrated CAL.toml or --result RESULT.json")
    if args.calibrated:
        cal = load_model(args.calibrated)
        check_compatible(nominal, cal, args.calibrated)
        return cal, args.calibrated, None
    from ..fit.belongs import model_of_result

    result = result_from_json(args.result)
    solved = model_of_result(result, nominal, args.result, args.model)  # with its terms
    forced = None
    if not result.calibrated:
        if not args.force:  # plan sets force=False and has no --force: it is never forced
            hint = " (--force uses it anyway)" if getattr(args, "forceable", True) else ""
            raise InputError(f"{args.result}: verdict {result.verdict!r} (success: "
                             f"{str(result.success).lower()}, status {result.status}); it is not "
                             f"a calibration{hint}")
        forced = f"FORCED: {args.result} has the verdict {result.verdict!r}, not a calibration"
        _warn(forced)
    return solved.with_deviations(result.deviations()), args.result, forced


#: Help of the options that several commands share, by argparse ``dest``.
COMMON_HELP = {
    "model": "robot model: a built-in name (tx60) or a model TOML file",
    "result": "result JSON of symcal solve",
    "calibrated": "calibrated model TOML (instead of --result)",
    "force": "use a result whose verdict is not 'calibrated'",
    "seed": "random seed",
    "quiet": "print only the files written and the warnings",
    "json": "write the figures as JSON here",
    "hessian": "Hessian handed to IPOPT: Gauss-Newton J^T J or the exact second derivative",
    "images": "image files (PNG, JPEG, TIFF, ...)",
    "urdf": "URDF file",
    "folder": "MUKCa robot folder (<position>/hole_0.csv, hole_1.csv)",
    "data": "campaign CSV",
    "tip": "tip link of the chain",
    "base": "base link of the chain (default: the URDF's root)",
    "tool": "the tip as a point (a ball: 3 offsets) or a frame (a camera: 6-D)",
    "out_train": "training campaign CSV to write",
    "out_test": "test campaign CSV to write",
}
#: Help of options particular to one command: ``{(command, dest): text}``.
SPECIFIC_HELP = {
    ("simulate", "spheres"): "number of spheres (default 4)",
    ("simulate", "poses_per_sphere"): "camera poses per sphere (default 50)",
    ("simulate", "branches"): "IK branch of each pose: random (default), or the one nearest "
                              "the home pose",
    ("verify", "moves"): "gauge moves of the distance protocol (80-440 mm)",
    ("verify", "n_poses"): "poses of the configuration test (each in every reachable branch)",
    ("plan", "criterion"): "design criterion: ds (log det of the Schur complement, D-optimal on "
                           "the robot parameters), a (trace of the covariance), task (tool "
                           "variance over --task-poses) or e (smallest eigenvalue)",
    ("plan", "min_per_sphere"): "rows kept per sphere at least",
    ("compensate", "mode"): "joint commands for the nominal controller, or corrected Cartesian "
                            "targets",
}


#: One example per subcommand, shown under its --help.
EXAMPLES = {
    "simulate": "symcal simulate --model tx60 --out campaign.csv --truth truth.json --seed 0",
    "solve": "symcal solve --model tx60 --data campaign.csv --out result.json --plot solve.png",
    "verify": "symcal verify --model tx60 --result result.json --truth truth.json",
    "analyze": "symcal analyze --model tx60 --data campaign.csv --json analysis.json",
    "measure": "symcal measure --camera cam.yaml --diameter 25.4 images/*.png --poses poses.csv "
               "--out campaign.csv",
    "camera": "symcal camera calibrate --board chessboard:9x6:25 board/*.png --out cam.yaml",
    "camera calibrate": "symcal camera calibrate --board chessboard:9x6:25 board/*.png "
                        "--out cam.yaml",
    "camera handeye": "symcal camera handeye --model tx60 --camera cam.yaml --board "
                      "chessboard:9x6:25 --joints board_joints.csv handeye/*.png --out "
                      "handeye.json --out-model cell.toml",
    "example-cell": "symcal example-cell --out . && symcal camera calibrate --board "
                    "chessboard:9x6:25 board/*.png --out cam.yaml",
    "locate": "symcal locate --model tx60 --camera cam.yaml --handeye handeye.json --diameter "
              "25.4 --joints locate_joints.csv locate/*.png --out spheres.csv",
    "urdf": "symcal urdf import robot.urdf --tip ball_link --out robot.toml",
    "urdf import": "symcal urdf import robot.urdf --tip ball_link --out robot.toml",
    "urdf export": "symcal urdf export --model cal.toml --urdf robot.urdf --out calibrated.urdf",
    "urdf expand": "symcal urdf expand robot.urdf.xacro --xacro-arg prefix:=arm_ "
                   "--package-path ~/ws/src --out robot.urdf",
    "import": "symcal import mukca data/panda_3 --spacing 50 --out panda_3.csv",
    "import mukca": "symcal import mukca data/panda_3 --spacing 50 --out panda_3.csv",
    "import motive": "symcal import motive --take east.csv --poses east_log.csv --out mocap.csv",
    "split": "symcal split panda_3.csv --train 0.7 --seed 0 --out-train train.csv "
             "--out-test test.csv",
    "evaluate": "symcal evaluate --model cal.toml --data test.csv --json heldout.json",
    "plan": "symcal plan --model tx60 --spheres spheres.csv --n-poses 60 --pairs 10 --out plan.csv",
    "compensate": "symcal compensate --model tx60 --result result.json --targets targets.csv "
                  "--out joints.csv",
    "errormap": "symcal errormap --model tx60 --result result.json --plot map.png",
    "demo": "symcal demo --out symcal-demo",
    "example": "symcal example --out .",
    "data": "symcal data path mukca",
    "data path": "symcal data path mukca",
}


class _HelpFormatter(argparse.HelpFormatter):
    """Shows the default of every option whose help does not already name it."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" not in text and action.default is not None and action.default is not False
                and action.default is not argparse.SUPPRESS and action.option_strings
                and action.nargs != 0):
            text += " (default: %(default)s)"
        return text


def _finish_help(parser, command=""):
    """Fill the help of every option from COMMON_HELP / SPECIFIC_HELP, recursively."""
    parser.formatter_class = _HelpFormatter
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            helps = {c.dest: c.help for c in a._choices_actions}
            for name, sp in a.choices.items():
                full = f"{command} {name}".strip()
                if not sp.description and helps.get(name):
                    sp.description = helps[name][0].upper() + helps[name][1:] + "."
                if not sp.epilog and full in EXAMPLES:
                    sp.epilog = "example: " + EXAMPLES[full]
                _finish_help(sp, full)
        if isinstance(a, argparse._SubParsersAction) and not a.help:
            a.help = "the subcommand"
        elif not a.help and a.dest != "help":
            a.help = SPECIFIC_HELP.get((command, a.dest)) or COMMON_HELP.get(a.dest)


def provenance(files: dict, argv=None) -> dict:
    """What made an output: symcal's version, the command line, the date, the input files.

    Parameters
    ----------
    files : dict
        ``{role: path}`` of the inputs (a built-in model name that is not a file is kept
        as its name, with no hash).
    argv : list of str, optional
        The command line; default ``sys.argv`` (shown as ``symcal ...``).
    """
    import datetime
    import platform
    import shlex
    import sys

    from .. import __version__
    from .._io import file_sha256, staged

    argv = list(sys.argv if argv is None else argv)
    if argv and Path(argv[0]).name in ("symcal", "__main__.py", "-m"):
        argv = ["symcal", *argv[1:]]
    entries = {}
    for role, path in files.items():
        if path is None:
            continue
        p = Path(str(path))
        entries[role] = ({"path": str(path), "sha256": file_sha256(p)} if staged(p).is_file()
                         else {"path": str(path), "sha256": None, "built_in": True})
    return {"symcal": __version__, "command": shlex.join(argv) if argv else "",
            "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "python": platform.python_version(), "files": entries}


#: The sigma options of solve and analyze, and the row kinds each one weighs.
SIGMA_ROWS = {"--sigma": ("point", "distance"), "--sigma-distance": ("distance",),
              "--sigma-contact": ("contact",), "--sigma-spacing": ("spacing",),
              "--tracker-sigma": ("tracker",), "--tracker-ppm": ("tracker",),
              "--tracker-sigma-angle": ("tracker_pose",)}


def typed(args):
    """``given(flag) -> bool``: whether the user typed option `flag` (in ``args.argv``, the
    command line main() records), for options whose default cannot tell."""
    argv = getattr(args, "argv", None) or []
    return lambda flag: any(a == flag or a.startswith(flag + "=") for a in argv)


def sigmas_without_rows(args, campaign, given) -> list:
    """One line for each sigma option `given` (``given(flag) -> bool``) that weighs no row of
    `campaign` (the run would ignore it), naming the options that weigh the rows it has."""
    import numpy as np

    present = {str(k) for k in np.unique(campaign.kind)}
    if len(campaign.tracker_rows):  # a tracker_pose row's position is a tracker row's
        present.add("tracker")
    weighs = {f: bool(present.intersection(r)) for f, r in SIGMA_ROWS.items()}
    right = [f for f, ok in weighs.items() if ok]
    out = []
    for flag, ok in weighs.items():
        if given(flag) and not ok:
            out.append(f"{flag}: {args.data} has no rows it weighs (its rows: "
                       f"{', '.join(sorted(present - {'spacing'})) or 'none'}); "
                       + (f"these are weighed by {', '.join(right)}" if right else
                          "nothing to weigh"))
    return out


def calibrated_from(cal_path):
    """``(campaign, result)`` as a model file's header names them (``solve --model-out``
    writes ``# Calibrated by symcal from DATA (result RESULT).``), the result as found (as
    written, or beside the model file; None if gone); None for a file symcal's solve did not
    write."""
    import re
    from pathlib import Path

    m = None
    try:
        with open(cal_path, errors="replace") as fh:
            for line in fh:  # the header's comment lines (a forced solve's comes first)
                if not line.startswith("#"):
                    break
                m = m or re.match(r"# Calibrated by symcal from (.+) \(result (.+)\)\.$",
                                  line.strip())
    except OSError:
        return None
    if not m:
        return None
    data, result = m.groups()
    found = next((w for w in (Path(result), Path(cal_path).parent / result) if w.is_file()),
                 None)
    return data, found
