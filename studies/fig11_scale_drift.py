"""Fig. 11: point constraints alone fix the shape, not the size: the sphere vectors scale.

A point-only campaign (no gauge pairs) of the paper's setting is solved with
symcal's default bounds. The global length scale is free, so the identified
robot is the true one scaled (a2 and d4 run to their bounds), and the
identified sphere centres move with it: each vector from the base to a sphere
centre keeps its direction and changes its length by about the same factor.
The optical axes still converge: the point residuals stay at the noise level.
The same campaign with 10 gauge pairs recovers the true vectors.

    python studies/fig11_scale_drift.py [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _common import parse, pyplot
from symcal.fit.identify import identify
from symcal.kinematics.model_toml import load_model
from symcal.plots import save_figure
from symcal.sim.simulate import SimulationSettings, simulate_campaign


def main(argv=None):
    args = parse(__doc__, argv)
    model = load_model("tx60")
    out, plots = {}, {}
    for label, pairs in (("point only", 0), ("point + distance", 10)):
        c, truth = simulate_campaign(model, None, SimulationSettings(n_pairs=pairs, seed=args.seed))
        r = identify(model, c)
        ratio, angle = {}, {}
        for g in c.sphere_groups:
            t, e = np.asarray(truth.spheres[g]), np.asarray(r.spheres[g])
            ratio[g] = float(np.linalg.norm(e) / np.linalg.norm(t))
            angle[g] = float(np.degrees(np.arccos(np.clip(t @ e / np.linalg.norm(t) /
                                                         np.linalg.norm(e), -1, 1))))
        out[label] = {"length_ratio": ratio, "direction_change_deg": angle,
                      "point_rms_mm": r.residuals["point_rms_mm"], "verdict": r.verdict,
                      "a2_ratio": (290 + r.parameters["a2"]["deviation"]) / (290 + truth.deviations["a2"]),
                      "d4_ratio": (310 + r.parameters["d4"]["deviation"]) / (310 + truth.deviations["d4"])}
        plots[label] = (truth.spheres, r.spheres)
        print(f"{label}: |c_identified| / |c_true| = "
              + ", ".join(f"{g} {v:.4f}" for g, v in ratio.items())
              + f"; a2, d4 ratio {out[label]['a2_ratio']:.4f}, {out[label]['d4_ratio']:.4f}; "
              f"point rms {r.residuals['point_rms_mm'] * 1e3:.1f} µm ({r.verdict})")
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for ax, (label, (true, ident)) in zip(axes, plots.items()):
        for k, g in enumerate(true):
            t, e = np.asarray(true[g]), np.asarray(ident[g])
            ax.annotate("", xy=(t[0], t[2]), xytext=(0, 0),
                        arrowprops=dict(arrowstyle="->", color="0.5", lw=1.5))
            ax.annotate("", xy=(e[0], e[2]), xytext=(0, 0),
                        arrowprops=dict(arrowstyle="->", color="C3", lw=1, ls="--"))
            ax.text(t[0], t[2] - 25, f"{g}: x{out[label]['length_ratio'][g]:.4f}", fontsize=8)
        P = np.array([true[g] for g in true] + [ident[g] for g in ident] + [[0, 0, 0]])
        ax.plot(P[:-1, 0], P[:-1, 2], ".", color="k", ms=3)
        pad = 80
        ax.set_xlim(P[:, 0].min() - pad, P[:, 0].max() + pad)
        ax.set_ylim(P[:, 2].min() - pad, P[:, 2].max() + pad)
        ax.plot([], [], color="0.5", label="true centre (base frame)")
        ax.plot([], [], color="C3", ls="--", label="identified centre")
        ax.plot(0, 0, "ks", ms=6)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("z [mm]")
        ax.set_title(f"{label}: point rms {out[label]['point_rms_mm'] * 1e3:.1f} µm, "
                     f"a2 x{out[label]['a2_ratio']:.4f}", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle("Fig. 11: base-to-sphere vectors; point constraints alone scale them", fontsize=11)
    fig.tight_layout()
    save_figure(fig, Path(args.out) / "fig11_scale_drift.png")
    (Path(args.out) / "fig11_scale_drift.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
