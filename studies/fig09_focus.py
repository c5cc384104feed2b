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

import numpy as np

from _common import parse, pyplot
from symcal.analysis import AnalysisSettings, analyze_campaign
from symcal.model import load_model
from symcal.plots import save_figure
from symcal.simulate import SimulationSettings, simulate_campaign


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
    fig, ax = plt.subplots(figsize=(10, 4))
    x = np.arange(len(names))
    for k, (label, r) in enumerate(res.items()):
        ax.bar(x + (k - 0.5) * 0.4, [r["std"][n] or np.nan for n in names], 0.4,
               label=f"{label}, condition {r['condition_number']:.0f}")
    ax.set_yscale("log")
    ax.set_xticks(x, names, rotation=90, fontsize=8)
    ax.set_ylabel("predicted std [mm or deg], sigma 0.02 mm")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    save_figure(fig, Path(args.out) / "fig09_focus.png")
    (Path(args.out) / "fig09_focus.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
