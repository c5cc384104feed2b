"""Fig. 9: fixed against changed focal length (one or two stand-offs).

The paper finds that with one focal length the parameters of joints 5 and 7
are poorly identified, and that a second focal length constrains the optical
axis. Here the same campaign size (4 spheres x 50 poses, 10 gauge pairs) is
analysed with stand-offs 150 mm only and 150/200 mm; the predicted standard
deviation of every parameter (sigma 0.02 mm) and the condition number show
the difference without any noise draw.

    python studies/fig09_focus.py [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path


from _common import bars_by_unit, parse, pyplot
from symcal.analysis.identifiability import AnalysisSettings, analyze_campaign
from symcal.kinematics.model_toml import load_model
from symcal.plots import save_figure
from symcal.sim.simulate import SimulationSettings, simulate_campaign


def main(argv=None):
    args = parse(__doc__, argv)
    model = load_model("tx60")
    names = list(model.identified)
    res = {}
    for label, standoffs in (("fixed focus (150 mm)", (150.0,)),
                             ("changed focus (150 / 200 mm)", (150.0, 200.0))):
        c, _ = simulate_campaign(model, None, SimulationSettings(standoffs=standoffs, sigma=0,
                                                                 sigma_z=0, seed=args.seed))
        a = analyze_campaign(model, c, settings=AnalysisSettings(sigma=0.02))
        res[label] = {"std": a["std"], "condition_number": a["condition_number"],
                      "rank": a["rank"]}
        print(f"{label}: rank {a['rank']}, condition {a['condition_number']:.1f}; std theta5 "
              f"{a['std']['theta5']:.5f} deg, alpha5 {a['std']['alpha5']:.5f} deg, theta7 "
              f"{a['std']['theta7']:.5f} deg, a7 {a['std']['a7']:.5f} mm")
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.5), gridspec_kw={"width_ratios": [1, 1.4]})
    bars_by_unit(axes[0], axes[1], names,
                 {f"{label}, condition {r['condition_number']:.0f}": r["std"]
                  for label, r in res.items()}, "predicted std (σ = 20 µm)")
    axes[1].legend(fontsize=8)
    fig.suptitle("Fig. 9: fixed against changed focus (4 spheres x 50 poses, 10 pairs)",
                 fontsize=11)
    fig.tight_layout()
    save_figure(fig, Path(args.out) / "fig09_focus.png")
    (Path(args.out) / "fig09_focus.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
