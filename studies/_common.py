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


def bars_by_unit(ax_len, ax_ang, names, series: dict, ylabel: str, log: bool = True):
    """Grouped bars of per-parameter values, lengths [µm] on `ax_len`, angles [mdeg] on `ax_ang`.

    `series` is ``{label: {name: value in mm or deg}}``; None values are skipped.
    """
    import numpy as np

    from symcal.kinematics.model import RobotModel

    k = len(series)
    width = 0.8 / k
    for ax, is_ang, unit in ((ax_len, False, "µm"), (ax_ang, True, "mdeg")):
        sel = [n for n in names if RobotModel.is_angle(n) == is_ang]
        x = np.arange(len(sel))
        for i, (label, vals) in enumerate(series.items()):
            v = np.array([np.nan if vals.get(n) is None else vals[n] * 1e3 for n in sel])
            ax.bar(x + (i - (k - 1) / 2) * width, v, width, label=label)
        if log:
            ax.set_yscale("log")
        ax.set_xticks(x, sel, rotation=70, fontsize=8)
        ax.set_ylabel(f"{ylabel} [{unit}]")
        ax.set_title("lengths" if not is_ang else "angles", fontsize=10)
        ax.grid(True, axis="y", which="both", alpha=0.3)


def protocol_figure(robots, ylabels, bars, path, note: str, ncol: int, zero: bool = False):
    """The held-out figure of the real-robot studies: the 70/30 split (left) and the fit on
    one position (right), one row per criterion, grouped bars per robot.

    `bars(proto, row) -> [(label, colour, values per robot)]`; `ylabels` one per row;
    `zero` draws the zero line (bars of a change).
    """
    import numpy as np

    plt = pyplot()
    fig, axes = plt.subplots(len(ylabels), 2, figsize=(14, 7.5), sharex=True)
    x = np.arange(len(robots))
    for col, proto in enumerate(("split", "fit_on")):
        for row, ylabel in enumerate(ylabels):
            ax = axes[row, col]
            series = bars(proto, row)
            w = 0.8 / len(series)
            for k, (label, colour, vals) in enumerate(series):
                ax.bar(x + (k - (len(series) - 1) / 2) * w, vals, w, color=colour, label=label,
                       edgecolor="k", linewidth=0.3)
            if zero:
                ax.axhline(0, color="k", lw=0.8)
            ax.set_ylabel(ylabel)
            ax.grid(True, axis="y", alpha=0.3)
            if row == 0:
                ax.set_title("70/30 split of every socket (mean of seeds)" if proto == "split"
                             else "fit on the authors' position, test on the others",
                             fontsize=10)
            ax.set_xticks(x, robots, rotation=30, ha="right", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=ncol, fontsize=9, frameon=False)
    fig.text(0.5, 0.005, note, ha="center", fontsize=8)
    fig.tight_layout(rect=(0, 0.02, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return axes
