"""The report's figures, as PNG bytes: sized for an A4 or Letter page, readable in grey.

The panels are :mod:`symcal.plots`' own (the same drawing as the command line's
``--plot`` files), at the page's width. Every figure picks its unit (µm below
1 mm, else mm) from its own values, and before/after pairs differ in marker,
hatch and lightness, not only in hue.
"""

from __future__ import annotations

import io

import numpy as np

__all__ = ["png", "residual_figure", "parameter_figure", "correlation_figure",
           "accuracy_figure", "verify_figure"]

#: Page-wide figure width [in]: 17 cm, inside A4 and Letter with 15 mm margins.
WIDTH = 6.7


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


def residual_figure(groups: list, kind_label: str) -> bytes:
    """|residual| per group: a box per group, the rejected rows as crosses.

    Parameters
    ----------
    groups : list of ``(name, used_mm, rejected_mm)``
    kind_label : str
        What a residual is (for the axis label).
    """
    from ..plots import unit_for

    plt = _plt()
    scale, unit = unit_for(np.concatenate([np.r_[u, r] for _, u, r in groups]))
    fig, ax = plt.subplots(figsize=(WIDTH, 2.5))
    ax.boxplot([np.asarray(u) * scale for _, u, _ in groups], whis=(5, 95), widths=0.6,
               flierprops={"marker": ".", "ms": 3, "mfc": "0.4", "mec": "0.4"},
               medianprops={"color": "k"})
    rejected = [(k + 1, np.asarray(r) * scale) for k, (_, _, r) in enumerate(groups) if len(r)]
    for n, (k, r) in enumerate(rejected):
        ax.plot(np.full(len(r), k), r, "x", color="#b2182b", ms=6, mew=1.5,
                label="rejected row" if n == 0 else None)
    names = [n for n, _, _ in groups]
    many = len(names) > 8
    ax.set_xticks(range(1, len(names) + 1), names, rotation=60 if many else 0,
                  ha="right" if many else "center", fontsize=7)
    ax.set_ylabel(f"|residual| [{unit}]")
    ax.set_xlabel(kind_label, fontsize=7)
    ax.set_title("residuals per group (box: quartiles, whiskers 5-95%)")
    if rejected:
        ax.legend(loc="upper right")
    ax.grid(True, axis="y", alpha=0.3)
    return png(fig)


def parameter_figure(parameters: dict) -> bytes:
    """Identified deviations with ±2 std bars, lengths and angles side by side."""
    from ..plots import plot_deviations

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 2.6))
    for ax, unit in zip(axes, ("mm", "deg")):
        plot_deviations(ax, parameters, unit)
    fig.tight_layout()
    return png(fig)


def correlation_figure(corr: dict) -> bytes:
    """Heat map of the parameter correlations (:func:`symcal.plots.plot_correlation`);
    `corr` is :func:`symcal.report.content.correlations`' output."""
    from ..plots import plot_correlation

    plt = _plt()
    side = min(WIDTH * 0.8, 2.0 + 0.16 * len(corr["names"]))
    fig, ax = plt.subplots(figsize=(side + 0.8, side))
    im = plot_correlation(ax, {"correlation": {"names": corr["names"],
                                               "matrix": corr["matrix"].tolist()},
                               "correlated_pairs": [{"a": a, "b": b} for a, b, _ in
                                                    corr["pairs"]]})
    ax.tick_params(labelsize=6)
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="correlation rho")
    return png(fig)


def accuracy_figure(xyz_mm: np.ndarray, std_mm: np.ndarray) -> bytes:
    """Predicted tool-position std over the workspace: its distribution, and a top view."""
    from ..plots import AFTER, unit_for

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
    """The paper's two protocols, before and after (:func:`symcal.plots.plot_verification`)."""
    from ..plots import plot_verification

    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(WIDTH, 3.0))
    plot_verification(a1, a2, before, after)
    fig.tight_layout()
    return png(fig)
