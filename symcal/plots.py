"""matplotlib figures. Only whoever plots imports this module (and matplotlib)."""

from __future__ import annotations

import numpy as np

from ._io import atomic_write

__all__ = ["plot_singular_values", "plot_correlation", "plot_deviations", "plot_verification",
           "unit_for", "analysis_figure", "solve_figure", "verify_figure", "save_figure",
           "plan_figure"]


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
    how = {"norm": "each column scaled to unit norm",
           "range": "each column times its expected deviation range"}
    sc = analysis["settings"]["scaling"]
    ax.set_ylabel(f"singular value of J\n({how.get(sc, sc + ' scaling')})", fontsize=9)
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
    from .analysis.identifiability import CORRELATED

    ax.set_title(f"correlation (|rho| > {CORRELATED:g} boxed, sign marked)")
    from matplotlib.patches import Rectangle

    for p in analysis["correlated_pairs"]:
        i, j = names.index(p["a"]), names.index(p["b"])
        for a, b in ((i, j), (j, i)):
            ax.add_patch(Rectangle((b - 0.5, a - 0.5), 1, 1, fill=False, ec="k", lw=1))
            # the sign in words too: red and blue are both dark on a grey printer
            ax.text(b, a, "+" if C[a, b] > 0 else "−", ha="center", va="center", color="w",
                    fontsize=6, fontweight="bold")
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


#: Before (light, hatched or hollow) and after (dark): apart in lightness, not only in hue,
#: so that a grey printer keeps them apart.
BEFORE, AFTER = "#f4a582", "#08306b"


def unit_for(values_mm) -> tuple:
    """``(scale, label)``: µm when every finite value is below 1 mm, else mm."""
    v = np.abs(np.asarray(values_mm, dtype=float))
    v = v[np.isfinite(v)]
    return (1000.0, "µm") if (not v.size or v.max() < 1.0) else (1.0, "mm")


def plot_deviations(ax, parameters: dict, unit: str) -> None:
    """:func:`symcal.plots_solve.plot_deviations`."""
    from .plots_solve import plot_deviations as plot

    plot(ax, parameters, unit)


def solve_figure(result, point_residuals_mm, distance_residuals_mm, path,
                 contact_residuals_mm=None) -> None:
    """:func:`symcal.plots_solve.solve_figure`: the deviations, the joint-error terms and the
    residuals of a solve."""
    from .plots_solve import solve_figure as figure

    figure(result, point_residuals_mm, distance_residuals_mm, path, contact_residuals_mm)


def plot_verification(a1, a2, before: dict, after: dict) -> None:
    """The paper's two protocols, before and after: gauge-move errors against the commanded
    length, and the scatter of each configuration-test pose; each panel in µm or mm."""
    eb = np.asarray(before["gauge"]["errors_mm"])
    ea = np.asarray(after["gauge"]["errors_mm"])
    scale, unit = unit_for(np.r_[eb, ea])
    a1.plot(before["gauge"]["lengths_mm"], eb * scale, "s", ms=4, mfc=BEFORE, mec="0.3",
            label=f"before (nominal): mean |e| {np.abs(eb).mean() * scale:.3g} {unit}")
    a1.plot(after["gauge"]["lengths_mm"], ea * scale, "o", ms=3, color=AFTER,
            label=f"after (calibrated): mean |e| {np.abs(ea).mean() * scale:.3g} {unit}")
    a1.axhline(0, color="k", lw=0.6)
    a1.set_xlabel("commanded gauge length [mm]")
    a1.set_ylabel(f"executed minus commanded length [{unit}]")
    a1.set_title("gauge moves (Fig. 13)")
    pb = np.asarray(before["configuration"]["per_pose_mm"])
    pa = np.asarray(after["configuration"]["per_pose_mm"])
    scale, unit = unit_for(np.r_[pb, pa])
    x = np.arange(1, len(pb) + 1)
    a2.bar(x - 0.2, pb * scale, 0.4, color=BEFORE, hatch="///", ec="0.3",
           label=f"before: mean {pb.mean() * scale:.3g} {unit}")
    a2.bar(x + 0.2, pa * scale, 0.4, color=AFTER,
           label=f"after: mean {pa.mean() * scale:.3g} {unit}")
    nb = [len(b) for b in before["configuration"].get("branches", [])]
    a2.set_xticks(x, [f"{k}\n({n} br.)" if nb else str(k) for k, n in
                      zip(x, nb or [0] * len(x))], fontsize=7)
    a2.set_xlabel("tool pose of the configuration test (IK branches reaching it)")
    a2.set_ylabel(f"mean distance from the centroid [{unit}]")
    a2.set_title("one tool pose in every IK branch (Fig. 14)")
    a2.set_ylim(0, 1.3 * max(pb.max(), pa.max()) * scale)
    for ax, loc in ((a1, "lower left"), (a2, "upper left")):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc=loc, framealpha=0.9)


def verify_figure(before: dict, after: dict, path) -> None:
    """Gauge-move errors and configuration scatter, before and after calibration
    (:func:`plot_verification`); the means are in the legends."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 4.8))
    plot_verification(a1, a2, before, after)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def errormap_figure(m: dict, path) -> None:
    """Heat maps on three slabs, one row per quantity (the nominal model's error; the
    calibrated model against the truth; the predicted std of the calibrated tool position,
    each present in `m`), and the histograms over the configurations below."""
    plt = _plt()
    planes = m["planes"]
    rows = [(k, t) for k, t in (
        ("nominal_mm", "|FK calibrated - FK nominal| [mm]"),
        ("residual_mm", "|FK calibrated - FK true| [mm]"),
        ("std_mm", "predicted std of the calibrated\ntool position [mm]"))
        if k in planes[0]]
    fig = plt.figure(figsize=(12, 3.7 * len(rows) + 3.4), layout="constrained")
    grid = fig.add_gridspec(len(rows) + 1, len(planes), height_ratios=[1] * len(rows) + [0.8])
    for r, (key, label) in enumerate(rows):
        vals = [np.array(p[key], float) for p in planes]
        finite = np.concatenate([v[np.isfinite(v)] for v in vals])
        vmax = float(np.percentile(finite, 99)) if finite.size else 1.0
        axes = [fig.add_subplot(grid[r, c]) for c in range(len(planes))]
        for ax, p, v in zip(axes, planes, vals):
            im = ax.pcolormesh(p["x_edges"], p["y_edges"], v, vmin=0, vmax=vmax,
                               cmap="viridis" if key != "std_mm" else "magma", shading="flat")
            ax.set_aspect("equal")
            ax.set_xlabel("x [mm]")
            ax.set_title(f"z = {p['z_mm']:.0f} ± {p['slab_mm'] / 2:.0f} mm", fontsize=10)
        axes[0].set_ylabel("y [mm]")
        fig.colorbar(im, ax=axes, shrink=0.9, label=label)
    fig.suptitle("where the nominal model is wrong: mean per cell over random configurations "
                 "(white: none reached it)", fontsize=11)
    ax = fig.add_subplot(grid[len(rows), :])
    h = m["histogram"]
    series = [(np.asarray(h["nominal_mm"]), "nominal model")]
    if "residual_mm" in h:
        series.append((np.asarray(h["residual_mm"]), "calibrated vs truth"))
    # Logarithmic bins: a calibrated error 100x smaller than the nominal one stays visible.
    allv = np.concatenate([v[v > 0] for v, _ in series])
    bins = np.geomspace(max(allv.min(), 1e-6), allv.max(), 60) if allv.size else 50
    for v, label in series:
        ax.hist(v[v > 0], bins=bins, alpha=0.7,
                label=f"{label} (median {np.median(v):.3g} mm)")
    if "std_mean_mm" in m["summary"] and np.isfinite(m["summary"]["std_mean_mm"]):
        ax.axvline(m["summary"]["std_mean_mm"], color="#b2182b", ls="--",
                   label=f"predicted std, mean {m['summary']['std_mean_mm']:.3g} mm")
    ax.set_xscale("log")
    ax.set_xlabel("position error [mm] (log scale)")
    ax.set_ylabel("configurations")
    ax.legend(fontsize=9)
    ax.set_title("over random configurations", fontsize=10)
    save_figure(fig, path)
    plt.close(fig)


def plan_figure(plan, path) -> None:
    """Predicted std per parameter (plan against random), relaxed weights, 3D camera poses."""
    from .kinematics.chain import Chain

    plt = _plt()
    r = plan.report
    names = r["parameters"]
    angle = np.array([u == "deg" for u in r["units"]])
    std_p = np.asarray(r["plan"]["std"])
    rnd = r.get("random_same_candidates")
    std_r = np.asarray(rnd["std"]) if rnd else None
    fig = plt.figure(figsize=(15, 9.5))
    gs = fig.add_gridspec(2, 3, height_ratios=[1, 1.25])
    ax_l, ax_a = fig.add_subplot(gs[0, 0:2]), fig.add_subplot(gs[0, 2])
    for ax, mask, scale, unit in ((ax_l, ~angle, 1e3, "µm"), (ax_a, angle, 1e3, "mdeg")):
        idx = np.flatnonzero(mask)
        x = np.arange(len(idx))
        if std_r is not None:
            ax.bar(x - 0.2, std_r[idx] * scale, 0.4, color="0.65",
                   label=f"random, {r['poses']} poses (median of {rnd['draws']})")
        ax.bar(x + 0.2, std_p[idx] * scale, 0.4, color="C0", label=f"plan, {r['poses']} poses")
        ax.set_xticks(x, [names[i] for i in idx], rotation=60, fontsize=8)
        ax.set_ylabel(f"predicted std [{unit}]")
        ax.grid(True, axis="y", alpha=0.3)
    ax_l.set_title(f"lengths (σ = {r['sigma_point_mm'] * 1e3:g} µm centring noise)")
    ax_a.set_title("angles")
    ax_l.legend(fontsize=8, loc="upper left")
    ax_w = fig.add_subplot(gs[1, 0])
    w = np.sort(plan.weights)[::-1]
    ax_w.plot(np.arange(1, len(w) + 1), w, color="C0", lw=1.5)
    ax_w.axvline(r["poses"], color="C3", ls="--", lw=1, label=f"{r['poses']} poses chosen")
    ax_w.set_xscale("log")
    ax_w.set_xlabel("candidate, by relaxed weight")
    ax_w.set_ylabel("relaxed weight w (0..1)")
    eff = r.get("efficiency")
    ax_w.set_title(f"relaxation: {r['candidates']['points']} candidates"
                   + (f", D-efficiency {eff:.3f}" if eff else ""), fontsize=10)
    ax_w.legend(fontsize=8)
    ax_w.grid(True, which="both", alpha=0.3)
    ax3 = fig.add_subplot(gs[1, 1:], projection="3d")
    c = plan.candidates
    T = Chain(plan.model).tool_pose(c.q[plan.points]) if len(plan.points) else None
    S = np.array(list(r["spheres"].values()))
    ax3.scatter(S[:, 0], S[:, 1], S[:, 2], s=80, c="k", marker="o", label="spheres")
    for name, xyz in r["spheres"].items():
        ax3.text(xyz[0], xyz[1], xyz[2] - 40, name, fontsize=9)
    if T is not None:
        hs = c.standoff[plan.points]
        for h, col in zip(sorted(set(hs)), ("C0", "C1", "C2", "C4")):
            sel = hs == h
            P, Z = T[sel, :3, 3], T[sel, :3, 2]
            ax3.scatter(P[:, 0], P[:, 1], P[:, 2], s=12, color=col, label=f"camera, {h:g} mm stand-off")
            ax3.quiver(P[:, 0], P[:, 1], P[:, 2], Z[:, 0], Z[:, 1], Z[:, 2], length=0.5 * h,
                       color=col, lw=0.6, arrow_length_ratio=0.1)
    if len(plan.pairs):
        P1, P2 = c.pair_P1[plan.pairs], c.pair_P2[plan.pairs]
        for a, b in zip(P1, P2):
            ax3.plot(*zip(a, b), color="C3", lw=1.5)
        ax3.plot([], [], color="C3", label="gauge pairs")
    ax3.set_xlabel("x [mm]"), ax3.set_ylabel("y [mm]"), ax3.set_zlabel("z [mm]")
    from matplotlib.ticker import MaxNLocator
    for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):  # few ticks: none overlap
        axis.set_major_locator(MaxNLocator(4))
    ax3.tick_params(labelsize=7)
    lims = np.array([ax3.get_xlim3d(), ax3.get_ylim3d(), ax3.get_zlim3d()])
    ax3.set_box_aspect(np.ptp(lims, axis=1))  # equal scale on the three axes
    ax3.set_title("planned camera poses (base frame; arrows: optical axes)", fontsize=10)
    ax3.legend(fontsize=8, loc="upper left")
    fig.suptitle(f"symcal plan: {r['model']}, {r['poses']} poses + {r['pairs']} pairs, "
                 f"criterion {r['criterion']}", fontsize=12)
    fig.tight_layout()
    save_figure(fig, path)


def choose_figure(report: dict, path) -> None:
    """A chosen subset of recorded rows against random subsets of every size."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    curve = report.get("random_curve")
    task = report["criterion"] == "task"
    key = "median_rms_mm" if task else "median"
    scale = 1e3 if task else 1.0
    if curve:
        ax.plot(curve["rows"], np.asarray(curve[key]) * scale, "o-", color="0.45",
                label=f"random subsets (median of {report['random']['draws']})")
    mine = report["predicted_rms_mm"] * scale if task else report["value"]
    ax.plot([report["rows"]], [mine], "*", ms=14, color="C3",
            label=f"chosen {report['rows']} rows ({report['criterion']})")
    allv = report["all_rows_predicted_rms_mm"] * scale if task else report["all_rows_value"]
    ax.axhline(allv, ls="--", color="C0", label=f"all {report['candidates']} recorded rows")
    eq = report.get("equivalent_random_rows")
    if eq:
        ax.axvline(eq, ls=":", color="C3", lw=1)
        ax.annotate(f"random needs ~{eq} rows", (eq, mine), textcoords="offset points",
                    xytext=(5, 8), color="C3", fontsize=9)
    ax.set_xlabel(f"{report['kind']} rows kept")
    ax.set_ylabel("predicted error of a recorded row\nfrom the parameters, RMS [µm]" if task
                  else f"criterion {report['criterion']} (larger is better)")
    ax.set_title(f"which {report['rows']} of {report['candidates']} recorded rows", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path)


def contact_plan_figure(plan, model, path) -> None:
    """A contact plan: predicted std per parameter, and the joint angles along the plan."""
    plt = _plt()
    r = plan.report
    names = r["parameters"]
    from .kinematics.model import RobotModel

    angle = np.array([RobotModel.is_angle(n) for n in names])
    std = np.asarray(r["plan"]["std"])
    fig, axes = plt.subplots(2, 1, figsize=(11, 8.5), gridspec_kw={"height_ratios": [1, 1.2]})
    ax = axes[0]
    x = np.arange(len(names))
    ax.bar(x[~angle], std[~angle] * 1e3, color="C0", label="lengths [µm]")
    ax.bar(x[angle], std[angle] * 1e3, color="C1", label="angles [mdeg]")
    ax.set_xticks(x, names, rotation=60, fontsize=8)
    ax.set_ylabel("predicted std [µm or mdeg]")
    eff = r.get("efficiency")
    ax.set_title(f"predicted std at 0.2 mm seating noise; D_s {r['value']:.2f}"
                 + (f", D-efficiency {eff:.3f} (certified bound)" if eff else ""), fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    lim = model.limits
    frac = (plan.q - lim[:, 0]) / (lim[:, 1] - lim[:, 0])
    k = np.arange(1, len(frac) + 1)
    for j in range(frac.shape[1]):
        ax.plot(k, frac[:, j], "-o", ms=2.5, lw=1, label=f"q{j + 1}")
    m = r["settings"]["margin_deg"] / (lim[:, 1] - lim[:, 0])
    ax.axhspan(0, float(m.max()), color="0.9"), ax.axhspan(1 - float(m.max()), 1, color="0.9")
    names_s = list(r["sockets"])
    starts = np.flatnonzero(np.r_[True, np.diff(plan.group) != 0])
    for s0 in starts:
        ax.axvline(s0 + 0.5, color="0.4", lw=0.8, ls=":")
        ax.text(s0 + 1, 1.02, names_s[plan.group[s0]], fontsize=8, va="bottom")
    ax.set_ylim(-0.02, 1.1)
    ax.set_xlabel("row of the plan (execution order)")
    ax.set_ylabel("joint angle, fraction of its range\n(grey: within the margin of a limit)")
    ax.set_title(f"joint motion: {r['joint_motion_deg']:.0f} deg along the plan, socket by socket",
                 fontsize=10)
    ax.legend(fontsize=7, ncol=frac.shape[1], loc="lower right")
    ax.grid(alpha=0.3)
    fig.suptitle(f"symcal plan --kind contact: {r['model']}, {r['rows']} rows on "
                 f"{len(r['sockets'])} sockets", fontsize=12)
    fig.tight_layout()
    save_figure(fig, path)
