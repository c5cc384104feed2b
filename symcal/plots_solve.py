"""matplotlib figures of a solve: the deviations with their bars, the joint-error terms, the
residuals (:func:`solve_figure`). Only whoever plots imports this module (and matplotlib)."""

from __future__ import annotations

import numpy as np

from .plots import AFTER, _plt, save_figure

__all__ = ["plot_deviations", "plot_terms", "solve_figure"]


def _bars(ax, x, dev, std, at, marker="o", color=AFTER, label="identified deviation ± 2 std"):
    """Deviations with ±2 std bars on an axis that spans the deviations and the typical bars:
    a bar far longer than the others (a term the data barely determine) is clipped at the
    edge, with its 2 std written there."""
    ax.errorbar(x[~at], dev[~at], yerr=2 * std[~at], fmt=marker, ms=4, capsize=3, color=color,
                label=label)
    if at.any():
        ax.plot(x[at], dev[at], "s", mfc="none", mec="#b2182b", ms=6, label="at a bound")
    reach = np.abs(dev) + np.nan_to_num(2 * std)
    lim = 1.15 * max(np.max(np.abs(dev)), np.percentile(reach, 75), 1e-12)
    clipped = reach > lim
    if clipped.any():
        ax.set_ylim(-lim, lim)
        for k in np.flatnonzero(clipped):
            ax.annotate(f"±{2 * std[k]:.2g}", (x[k], -0.97 * lim), ha="center", va="bottom",
                        fontsize=6, color="#b2182b", rotation=90)
    ax.axhline(0, color="k", lw=0.5)


def _entries(parameters, names):
    dev = np.array([parameters[n]["deviation"] for n in names], float)
    std = np.array([np.nan if parameters[n]["std"] is None else parameters[n]["std"]
                    for n in names], float)
    return dev, std, np.array([bool(parameters[n]["at_bound"]) for n in names])


def plot_deviations(ax, parameters: dict, unit: str) -> None:
    """Identified deviations of the parameters in `unit` (mm or deg) with ±2 std bars
    (a bar far longer than the others is clipped, its 2 std written at the edge)."""
    names = [n for n, v in parameters.items() if v["unit"] == unit]
    if not names:
        ax.set_axis_off()
        return
    x = np.arange(len(names))
    _bars(ax, x, *_entries(parameters, names))
    ax.set_xticks(x, names, rotation=90, fontsize=7)
    ax.set_ylabel(f"deviation from nominal [{unit}]")
    ax.set_title("lengths" if unit == "mm" else "angles", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)


def plot_terms(ax, parameters: dict) -> None:
    """The joint-error terms with ±2 std bars: harmonics [deg] on the left axis, gravity
    compliance [deg/Nm] (squares) on the right."""
    from .kinematics.model import is_term

    harm = [n for n, v in parameters.items() if is_term(n) and v["unit"] == "deg"]
    comp = [n for n, v in parameters.items() if is_term(n) and v["unit"] != "deg"]
    x = np.arange(len(harm) + len(comp))
    if harm:
        _bars(ax, x[:len(harm)], *_entries(parameters, harm), label="harmonic ± 2 std")
        ax.set_ylabel("harmonic amplitude [deg]")
    if comp:
        ax2 = ax.twinx() if harm else ax
        _bars(ax2, x[len(harm):], *_entries(parameters, comp), marker="s", color="#b35806",
              label="compliance ± 2 std")
        ax2.set_ylabel("compliance [deg/Nm]", color="#b35806")
        if harm:
            h1, l1 = ax.get_legend_handles_labels()
            h2, l2 = ax2.get_legend_handles_labels()
            ax.legend(h1 + h2, l1 + l2, fontsize=8)
    if not comp:
        ax.legend(fontsize=8)
    ax.set_xticks(x, harm + comp, rotation=90, fontsize=7)
    ax.set_title("joint-error terms", fontsize=10)
    ax.grid(True, alpha=0.3)


def solve_figure(result, point_residuals_mm, distance_residuals_mm, path,
                 contact_residuals_mm=None) -> None:
    """Identified deviations with 2-std bars, and the residual distributions.

    Parameters
    ----------
    result : Result
    point_residuals_mm : ndarray, shape (n_point_rows, 2), [mm]
    distance_residuals_mm : ndarray, shape (n_pairs,), [mm]
    contact_residuals_mm : ndarray, shape (n_contact_rows, 3), [mm], optional
    """
    from .kinematics.model import is_term

    plt = _plt()
    geo = {n: v for n, v in result.parameters.items() if not is_term(n)}
    terms = len(geo) < len(result.parameters)
    fig, axes = plt.subplots(1, 3 + terms, figsize=(16 + 5 * terms, 4.8),
                             gridspec_kw={"width_ratios": [1.2, 1.2] + [1.4] * terms + [1]})
    a_len, a_ang, a2 = axes[0], axes[1], axes[-1]
    for ax, unit in ((a_len, "mm"), (a_ang, "deg")):
        plot_deviations(ax, geo, unit)
    if terms:
        plot_terms(axes[2], result.parameters)
    fig.suptitle(f"verdict: {result.verdict} (IPOPT: {result.status})", fontsize=11)
    r = np.asarray(point_residuals_mm).ravel()
    if r.size:
        a2.hist(r * 1000, bins=40, alpha=0.7,
                label=f"point x, y (rms {np.sqrt(np.mean(r ** 2)) * 1000:.1f} µm)")
    d = np.asarray(distance_residuals_mm)
    if d.size:
        a2.hist(d * 1000, bins=max(5, d.size // 2), alpha=0.7,
                label=f"distance (rms {np.sqrt(np.mean(d ** 2)) * 1000:.1f} µm)")
    cr = np.zeros((0, 3)) if contact_residuals_mm is None else np.asarray(contact_residuals_mm)
    if cr.size:
        e = np.linalg.norm(cr, axis=1)
        a2.hist(e * 1000, bins=40, alpha=0.7,
                label=f"contact |r| (rms {np.sqrt(np.mean(e ** 2)) * 1000:.0f} µm)")
    a2.set_xlabel("residual [µm]")
    a2.set_ylabel("count per bin (point: x and y each;\ndistance: one per pair; contact: one per row)",
                  fontsize=8)
    a2.set_title("residuals", fontsize=10)
    a2.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
