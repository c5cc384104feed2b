"""Fig. 7: the initial sphere centre from two optical axes.

Each point row gives an optical axis (shifted by the measured centring
error) that passes, up to noise and model error, through the sphere centre.
Two axes meet, in the least-squares sense, at the midpoint of their common
perpendicular: the paper's initial value of the centre. For the paper's
setting (nominal model, true robot by Table 2, noise 0.02 mm) this study
measures the distance of that midpoint from the true centre over every pair
of a sphere's rows, against the angle between the two axes, and the error of
the pair symcal uses (the two furthest from parallel).

    python studies/fig07_initial_centre.py [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _common import parse, pyplot
from symcal.measurements.centres import _closest_point_of_lines, initial_sphere_centres
from symcal.kinematics.chain import Chain
from symcal.kinematics.model_toml import load_model
from symcal.plots import save_figure
from symcal.sim.simulate import SimulationSettings, simulate_campaign


def main(argv=None):
    args = parse(__doc__, argv)
    model = load_model("tx60")
    c, truth = simulate_campaign(model, None, SimulationSettings(seed=args.seed))
    chain = Chain(model)
    C0 = initial_sphere_centres(chain, c)
    angles, errs, used = [], [], {}
    for k, g in enumerate(c.sphere_groups):
        rows = np.flatnonzero((c.group == g) & (c.kind == "point"))
        T = chain.tool_pose(c.q[rows])
        o = np.einsum("nij,nj->ni", T[:, :3, :3],
                      np.column_stack([c.xyz[rows, :2], np.zeros(len(rows))])) + T[:, :3, 3]
        d = T[:, :3, 2]
        true = np.asarray(truth.spheres[g])
        for i in range(len(rows)):
            for j in range(i + 1, len(rows)):
                ang = np.degrees(np.arccos(np.clip(abs(d[i] @ d[j]), 0, 1)))
                if ang < 0.5:
                    continue
                p = _closest_point_of_lines(o[i], d[i], o[j], d[j])
                angles.append(ang)
                errs.append(np.linalg.norm(p - true))
        used[g] = float(np.linalg.norm(C0[k] - true))
    angles, errs = np.array(angles), np.array(errs)
    bins = [0.5, 5, 10, 20, 40, 80]
    med = {f"{a:g}-{b:g} deg": float(np.median(errs[(angles >= a) & (angles < b)]))
           for a, b in zip(bins[:-1], bins[1:]) if np.any((angles >= a) & (angles < b))}
    out = {"pairs": int(len(errs)), "median_error_mm_by_angle": med,
           "symcal_initial_error_mm": used,
           "symcal_initial_error_max_mm": max(used.values())}
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    ax.loglog(angles, errs, ".", ms=2, alpha=0.3, color="C0", label="every pair of rows")
    for g, e in used.items():
        ax.axhline(e, color="C3", lw=0.8, ls="--")
    ax.plot([], [], color="C3", ls="--", label="symcal's pair (furthest from parallel), per sphere")
    ax.set_xlabel("angle between the two optical axes [deg]")
    ax.set_ylabel("midpoint of the common perpendicular\nfrom the true centre [mm]")
    ax.set_title("Fig. 7: the initial sphere centre from two optical axes", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, Path(args.out) / "fig07_initial_centre.png")
    (Path(args.out) / "fig07_initial_centre.json").write_text(json.dumps(out, indent=1) + "\n")
    print(f"{len(errs)} pairs; median error by axis angle: "
          + ", ".join(f"{k}: {v:.2f} mm" for k, v in med.items())
          + f"; symcal's initial centres within {out['symcal_initial_error_max_mm']:.2f} mm")


if __name__ == "__main__":
    main()
