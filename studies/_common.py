"""Shared argument handling for the studies (headless matplotlib, --seed, --out)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def parse(doc: str, argv=None, **extra):
    os.environ.setdefault("MPLBACKEND", "Agg")
    ap = argparse.ArgumentParser(description=doc.strip().split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="paper_figures", help="output folder")
    for name, (kind, default, help_) in extra.items():
        if kind is bool:
            ap.add_argument(f"--{name.replace('_', '-')}", action="store_true", help=help_)
        else:
            ap.add_argument(f"--{name.replace('_', '-')}", type=kind, default=default, help=help_)
    args = ap.parse_args(argv)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    return args


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt
