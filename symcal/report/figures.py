"""The report's figures, as PNG bytes: sized for an A4 or Letter page, readable in grey.

Every figure picks its unit (µm below 1 mm, else mm) from its own values, and
before/after pairs differ in marker, hatch and lightness, not only in hue.
"""

from __future__ import annotations

import io

import numpy as np

__all__ = ["png", "unit_for", "residual_figure", "parameter_figure", "correlation_figure",
           "accuracy_figure", "verify_figure"]

#: Page-wide figure width [in]: 17 cm, inside A4 and Letter with 15 mm margins.
WIDTH = 6.7
#: Before (light, hatched) and after (dark): apart in lightness for a grey printer.
BEFORE, AFTER = "#f4a582", "#08306b"


def _plt():
    from ..plots import _plt as plots_plt

    plt = plots_plt()
    plt.rcParams.update({"font.size": 8, "axes.titlesize": 9, "axes.labelsize": 8,
                         "legend.fontsize": 7})
    return plt


def png(fig, dpi: int = 150) -> bytes:
    """The figure as PNG bytes (and closed)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def unit_for(values_mm) -> tuple:
    """``(scale, label)``: µm when every finite value is below 1 mm, else mm."""
    v = np.abs(np.asarray(values_mm, dtype=float))
    v = v[np.isfinite(v)]
    return (1000.0, "µm") if (not v.size or v.max() < 1.0) else (1.0, "mm")


def residual_figure(groups: list, kind_label: str) -> bytes:
    """|residual| per group: a box per group, the rejected rows as crosses.

    Parameters
    ----------
    groups : list of ``(name, used_mm, rejected_mm)``
    kind_label : str
        What a residual is (for the axis label).
    """
    plt = _plt()
    allv = np.concatenate([np.r_[u, r] for _, u, r in groups]) if groups else np.zeros(1)
    scale, unit = unit_for(allv)
    fig, ax = plt.subplots(figsize=(WIDTH, 2.2 + 0.0 * len(groups)))
    data = [np.asarray(u) * scale for _, u, _ in groups]
    ax.boxplot(data, whis=(5, 95), showfliers=True, widths=0.6,
               flierprops={"marker": ".", "ms": 3, "mfc": "0.4", "mec": "0.4"},
               medianprops={"color": "k"})
    for k, (_, _, rej) in enumerate(groups):
        if len(rej):
            ax.plot(np.full(len(rej), k + 1), np.asarray(rej) * scale, "x", color="#b2182b",
                    ms=6, mew=1.5, label="rejected row" if k == next(
                        i for i, g in enumerate(groups) if len(g[2])) else None)
    names = [n for n, _, _ in groups]
    ax.set_xticks(range(1, len(names) + 1), names, rotation=60 if len(names) > 8 else 0,
                  ha="right" if len(names) > 8 else "center", fontsize=7)
    ax.set_ylabel(f"{kind_label} [{unit}]")
    ax.set_title("residuals per group (box: quartiles, whiskers 5-95%)")
    if any(len(g[2]) for g in groups):
        ax.legend(loc="upper right")
    ax.grid(True, axis="y", alpha=0.3)
    return png(fig)


def parameter_figure(parameters: dict) -> bytes:
    """Identified deviations with ±2 std bars, lengths and angles side by side."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 2.6))
    for ax, unit in zip(axes, ("mm", "deg")):
        names = [n for n, v in parameters.items() if v["unit"] == unit]
        if not names:
            ax.set_axis_off()
            continue
        dev = np.array([parameters[n]["deviation"] for n in names])
        std = np.array([np.nan if parameters[n]["std"] is None else parameters[n]["std"]
                        for n in names])
        at = np.array([bool(parameters[n]["at_bound"]) for n in names])
        x = np.arange(len(names))
        ax.errorbar(x[~at], dev[~at], yerr=2 * np.nan_to_num(std[~at]), fmt="o", ms=3,
                    capsize=2, color=AFTER, label="deviation ± 2 std")
        if at.any():
            ax.plot(x[at], dev[at], "s", mfc="none", mec="#b2182b", ms=6, label="at a bound")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xticks(x, names, rotation=90, fontsize=6)
        ax.set_ylabel(f"deviation from nominal [{unit}]")
        ax.set_title("lengths" if unit == "mm" else "angles")
        ax.legend(loc="best")
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return png(fig)


def correlation_figure(names: list, C: np.ndarray, threshold: float) -> bytes:
    """Heat map of the parameter correlations; pairs above `threshold` boxed."""
    from matplotlib.patches import Rectangle

    plt = _plt()
    n = len(names)
    side = min(WIDTH * 0.8, 2.0 + 0.16 * n)
    fig, ax = plt.subplots(figsize=(side + 0.8, side))
    im = ax.imshow(C, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(n), names, rotation=90, fontsize=6)
    ax.set_yticks(range(n), names, fontsize=6)
    for i in range(n):
        for j in range(n):
            if i != j and abs(C[i, j]) > threshold:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="k", lw=1))
                # the sign in words too: red and blue are both dark on a grey printer
                ax.text(j, i, "+" if C[i, j] > 0 else "−", ha="center", va="center",
                        color="w", fontsize=6, fontweight="bold")
    ax.set_title(f"correlation of the identified parameters (|rho| > {threshold:g} boxed, "
                 "sign marked)")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="correlation rho")
    return png(fig)


def accuracy_figure(xyz_mm: np.ndarray, std_mm: np.ndarray) -> bytes:
    """Predicted tool-position std over the workspace: its distribution, and a top view."""
    plt = _plt()
    scale, unit = unit_for(std_mm)
    s = std_mm * scale
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(WIDTH, 2.8))
    a1.hist(s, bins=40, color=AFTER, alpha=0.85)
    for q, ls in ((50, "-"), (95, "--")):
        v = np.percentile(s, q)
        a1.axvline(v, color="#b2182b", ls=ls, lw=1, label=f"{q}th percentile {v:.3g} {unit}")
    a1.set_xlabel(f"predicted std of the tool position [{unit}]")
    a1.set_ylabel("configurations per bin")
    a1.set_title("over random configurations in the joint limits")
    a1.legend()
    sc = a2.scatter(xyz_mm[:, 0], xyz_mm[:, 1], c=s, s=3, cmap="viridis")
    a2.set_aspect("equal", adjustable="datalim")
    a2.set_xlabel("x [mm]")
    a2.set_ylabel("y [mm]")
    a2.set_title("top view of the tool positions")
    fig.colorbar(sc, ax=a2, label=f"std [{unit}]")
    fig.tight_layout()
    return png(fig)


def verify_figure(before: dict, after: dict) -> bytes:
    """The paper's two protocols, before and after calibration."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(WIDTH, 2.8))
    eb = np.asarray(before["gauge"]["errors_mm"])
    ea = np.asarray(after["gauge"]["errors_mm"])
    scale, unit = unit_for(np.r_[eb, ea])
    a1.plot(before["gauge"]["lengths_mm"], eb * scale, "s", ms=4, mfc=BEFORE, mec="0.3",
            label="before (nominal)")
    a1.plot(after["gauge"]["lengths_mm"], ea * scale, "o", ms=3, color=AFTER,
            label="after (calibrated)")
    a1.axhline(0, color="k", lw=0.6)
    a1.set_xlabel("commanded gauge length [mm]")
    a1.set_ylabel(f"executed minus commanded [{unit}]")
    a1.set_title("gauge moves: distance error")
    pb = np.asarray(before["configuration"]["per_pose_mm"])
    pa = np.asarray(after["configuration"]["per_pose_mm"])
    scale, unit = unit_for(np.r_[pb, pa])
    x = np.arange(1, len(pb) + 1)
    a2.bar(x - 0.2, pb * scale, 0.4, color=BEFORE, hatch="///", ec="0.3", label="before")
    a2.bar(x + 0.2, pa * scale, 0.4, color=AFTER, label="after")
    a2.set_xticks(x)
    a2.set_xlabel("tool pose of the configuration test")
    a2.set_ylabel(f"mean distance from the centroid [{unit}]")
    a2.set_title("one pose in every IK branch: scatter")
    for ax in (a1, a2):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    fig.tight_layout()
    return png(fig)
