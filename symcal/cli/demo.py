"""``symcal demo``, ``symcal example`` and ``symcal data path``: the built-in default run,
the walk-through's example inputs, and where the public data is."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from ..errors import InputError
from ._common import EXIT_NOT_CONVERGED, EXIT_OK, _warn, provenance
from ._paths import FileRoles
from ._report import (_summary, _verify, _write_calibrated, format_parameter_table,
                      format_verification)

def cmd_demo(args) -> int:
    from ..measurements.campaign_csv import campaign_to_csv
    from ..fit.identify import Identification, SolveOptions
    from ..kinematics.model_toml import load_model
    from ..sim.simulate import SimulationSettings, simulate_campaign
    from ..sim.truth import truth_to_json
    from ..use.verify import VerifySettings
    from .._io import atomic_write

    out = Path(args.out)
    if args.report and Path(args.report).suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--report {args.report}: the report is an HTML page; name it .html")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder (the demo writes several "
                         "files into a folder)")
    model = load_model("tx60")
    print(f"symcal demo: {model.name}, the paper's setting (4 spheres x 50 poses at stand-offs "
          "150/200 mm, 10 gauge pairs, sigma 0.02 mm)")
    campaign, truth = simulate_campaign(model, None, SimulationSettings(seed=args.seed))
    campaign_to_csv(campaign, out / "campaign.csv")
    truth_to_json(truth, out / "truth.json")
    result = replace(Identification(model, campaign).solve(SolveOptions()),
                     provenance=provenance({"model": "tx60", "data": out / "campaign.csv"},
                                           args.argv))
    result.to_json(out / "result.json")
    print()
    print(format_parameter_table(result, truth.deviations))
    print(_summary(result))
    for w in result.warnings:
        _warn(w)
    wrote = _write_calibrated(model, result, out / "tx60-calibrated.toml",
                              "Calibrated by symcal demo.", force=False)
    before, after = _verify(model, result.deviations(), truth.deviations, VerifySettings())
    with atomic_write(out / "verify.json") as fh:
        json.dump({"before": before, "after": after}, fh, indent=2)
    print()
    print(format_verification(before, after))
    print(f"\nfiles in {out}/: campaign.csv truth.json result.json verify.json"
          + (" tx60-calibrated.toml" if wrote else ""))
    if args.report:
        from ..report.page import Inputs, write_report
        write_report(Inputs(result, out / "result.json", model, campaign, out / "campaign.csv",
                            "tx60", {"before": before, "after": after},
                            command=" ".join(args.argv)), args.report)
        print(f"wrote {args.report}: the calibration report (open it in a browser)")
    return EXIT_OK if result.calibrated else EXIT_NOT_CONVERGED


def cmd_example(args) -> int:
    from .._io import staged_folder
    from ..sim.examples import write_examples

    out = Path(args.out)
    with staged_folder(out, args.force) as stage:  # together, at the end of the run
        written = write_examples(stage, args.seed)
    print(f"wrote {len(written)} files in {out}/: board/ (chessboard views), images/ and "
          "poses.csv (sphere images and their joints), targets.csv, spheres.csv, "
          "my_robot.toml, example_camera_true.yaml")
    return EXIT_OK


def data_path(name: str) -> Path:
    """The folder of the public data set `name` (``mukca``), or an InputError saying where
    it was looked for."""
    import os

    env = os.environ.get("SYMCAL_MUKCA")
    looked = []
    if env:
        if (Path(env) / "data").is_dir():
            return Path(env).resolve()
        raise InputError(f"SYMCAL_MUKCA={env}: not the {name} data set (no data/ folder in it)")
    starts = [Path(__file__).resolve().parents[1], Path.cwd().resolve()]
    for start in starts:
        for folder in (start, *start.parents):
            cand = folder / "shared" / "data" / "mukca"
            if (cand / "data").is_dir():
                return cand
        looked.append(f"shared/data/mukca above {start}")
    raise InputError(f"the {name} data set was not found (looked in {'; '.join(looked)}): set "
                     "SYMCAL_MUKCA to its folder")


def cmd_data_path(args) -> int:
    print(data_path(args.name))
    return EXIT_OK


def add_parsers(sub) -> None:
    """The ``demo``, ``example`` and ``data`` subcommands."""
    s = sub.add_parser("demo", help="simulate, solve and verify the TX60 in the paper's setting")
    s.add_argument("--out", default="symcal-demo", help="output folder (default symcal-demo)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--report", metavar="REPORT.html",
                   help="also write the calibration report of the demo (one HTML page)")
    s.set_defaults(func=cmd_demo, files=FileRoles(outputs=("report",), folders=("out",)))

    s = sub.add_parser("example", help="write example inputs for the walk-through: chessboard "
                       "views, sphere images with their poses, targets, spheres",
                       description="Example inputs rendered from a simulated TX60 cell, so that "
                       "every command of the tutorials (docs/tutorials/) runs before a cell exists.",
                       epilog="example: symcal example --out . && symcal camera calibrate "
                       "--board chessboard:9x6:25 board/*.png --out cam.yaml")
    s.add_argument("--out", default=".", help="folder to write into (default: the current one)")
    s.add_argument("--force", action="store_true",
                   help="replace files of the same names in --out (without it, a folder that "
                        "holds other files of those names is refused)")
    s.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    s.set_defaults(func=cmd_example, files=FileRoles(folders=("out",)))
    s = sub.add_parser("data", help="where the public example data is (the MUKCa robots)")
    dsub = s.add_subparsers(dest="data_command", required=True, metavar="path")
    d = dsub.add_parser("path", help="print the folder of a data set",
                        description="Print the folder of a public data set: $SYMCAL_MUKCA, "
                        "else ../shared/data/mukca beside the source tree or above the current "
                        "folder.", epilog="example: symcal urdf import \"$(symcal data path "
                        "mukca)/urdf/panda.urdf\" --tip ball_link --out panda.toml")
    d.add_argument("name", choices=("mukca",), help="the data set")
    d.set_defaults(func=cmd_data_path)
