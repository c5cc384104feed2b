"""matplotlib figures. Only whoever plots imports this module (and matplotlib)."""

from __future__ import annotations

import numpy as np

from ._io import atomic_write

__all__ = ["plot_singular_values", "plot_correlation", "analysis_figure", "save_figure"]


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - a backend already in use
            pass
    import matplotlib.pyplot as plt
    return plt


def plot_singular_values(ax, analysis: dict):
    """Scaled singular values on a log axis, with the rank tolerance."""
    s = np.asarray(analysis["singular_values"], dtype=float)
    k = np.arange(1, len(s) + 1)
    rank = analysis["rank"]
    ax.semilogy(k[:rank], np.maximum(s[:rank], 1e-300), "o-", color="C0", label="identifiable")
    if rank < len(s):
        ax.semilogy(k[rank:], np.maximum(s[rank:], 1e-18), "x", color="C3", ms=9,
                    label="unidentifiable")
    tol = analysis["settings"]["rank_rtol"] * s[0]
    ax.axhline(tol, color="C3", ls="--", lw=1, label=f"rank tolerance ({analysis['settings']['rank_rtol']:g} s_max)")
    ax.set_xlabel("index")
    ax.set_ylabel(f"singular value ({analysis['settings']['scaling']} scaling)")
    ax.set_title(f"rank {rank} of {analysis['n_parameters']}, condition {analysis['condition_number']:.3g}")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)


def plot_correlation(ax, analysis: dict):
    """Heat map of the parameter correlation matrix."""
    names = analysis["correlation"]["names"]
    C = np.array([[np.nan if v is None else v for v in row]
                  for row in analysis["correlation"]["matrix"]], dtype=float)
    im = ax.imshow(C, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set_title("correlation (|rho| > 0.9 boxed)")
    from matplotlib.patches import Rectangle

    for p in analysis["correlated_pairs"]:
        i, j = names.index(p["a"]), names.index(p["b"])
        for a, b in ((i, j), (j, i)):
            ax.add_patch(Rectangle((b - 0.5, a - 0.5), 1, 1, fill=False, ec="k", lw=1))
    return im


def save_figure(fig, path) -> None:
    """Save atomically (the format from the suffix)."""
    from pathlib import Path

    fmt = Path(path).suffix.lstrip(".") or "png"
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=130, bbox_inches="tight")


def analysis_figure(analysis: dict, path) -> None:
    """Singular-value spectrum and correlation heat map side by side."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 5.5))
    plot_singular_values(a1, analysis)
    im = plot_correlation(a2, analysis)
    fig.colorbar(im, ax=a2, fraction=0.046, pad=0.04)
    save_figure(fig, path)
    plt.close(fig)
