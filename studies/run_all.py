"""Regenerate every figure and table of ``paper_figures/`` and its README, in one command.

    python studies/run_all.py [--quick] [--out paper_figures] [--jobs 2] [--only NAME,...]

``--quick`` runs every study with small settings (a smoke run of a few
minutes; CI runs it in the tests). The full run takes about 15 minutes on
the project's 2-core machine. The README table is rendered from the JSONs
the studies wrote (``paper_readme.render``), so its numbers cannot go stale.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: name -> (full arguments, quick arguments)
STUDIES = {
    "vision_accuracy": ([], ["--images", "6"]),
    "vision_shading": ([], ["--images", "2"]),
    "vision_pbr": ([], []),
    "closed_loop_lighting": (["--poses", "20", "--pairs", "8"],
                             ["--poses", "8", "--pairs", "6", "--lightings", "flat disc"]),
    "fig07_initial_centre": ([], []),
    "fig08_collapse": ([], ["--iterations", "6"]),
    "fig09_focus": ([], []),
    "fig10_fig12_noise": (["--draws", "20"], ["--draws", "2"]),
    "fig11_scale_drift": ([], []),
    "table2": ([], []),
    "fig13_fig14_verify": ([], []),
    "error_budget": (["--draws", "12"], ["--quick"]),
    "plan_gain": ([], ["--draws", "2", "--mc-draws", "3", "--views", "12", "--copt-iters", "20"]),
    "mukca_holdout": ([], ["--seeds", "1"]),
    "mukca_prior": ([], ["--priors", "0.6/0.3,0.4/0.25"]),
    "prior_rules": ([], ["--rules", "evidence,student:1"]),
    "nongeometric": ([], ["--robots", "panda_7", "--seeds", "1"]),
    "plan_real": ([], ["--robots", "panda_7", "--seeds", "1", "--draws", "3"]),
}
JOBS = {"fig10_fig12_noise", "error_budget", "plan_gain", "plan_real"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(HERE.parent / "paper_figures"))
    ap.add_argument("--jobs", type=int, default=2, help="processes of the Monte-Carlo studies")
    ap.add_argument("--only", help="comma-separated study names")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.path.insert(0, str(HERE))
    names = args.only.split(",") if args.only else list(STUDIES)
    unknown = [n for n in names if n not in STUDIES]
    if unknown:
        ap.error(f"unknown study {', '.join(unknown)}; the studies are {', '.join(STUDIES)}")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    times = {}
    t0 = time.perf_counter()
    for name in names:
        full, quick = STUDIES[name]
        extra = (quick if args.quick else full) + ["--out", args.out, "--seed", str(args.seed)]
        if name in JOBS:
            extra += ["--jobs", str(args.jobs)]
        if (name.startswith("mukca") or name in ("nongeometric", "plan_real", "prior_rules")) and not (HERE.parents[1] / "shared" / "data" / "mukca").is_dir():
            print(f"== {name}: skipped (no ../shared/data/mukca)")
            continue
        print(f"== {name}", flush=True)
        t = time.perf_counter()
        importlib.import_module(name).main(extra)
        times[name] = time.perf_counter() - t
        print(f"   {times[name]:.1f} s", flush=True)
    import paper_readme
    (Path(args.out) / "README.md").write_text(paper_readme.render(args.out))
    total = time.perf_counter() - t0
    print(f"all done in {total / 60:.1f} min: " + ", ".join(f"{k} {v:.0f} s" for k, v in times.items()))


if __name__ == "__main__":
    main()
