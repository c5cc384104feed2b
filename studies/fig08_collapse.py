"""Fig. 8: without bounds, a point-only identification collapses towards zero length.

Point-only campaign (no gauge distances): the IPOPT iterates are followed by
re-solving with an increasing iteration limit. Without bounds a2 and d4 run to
zero (the paper's "special solution"); with symcal's default bounds they stop
at the bound, flagged.

    python studies/fig08_collapse.py [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

from _common import parse, pyplot
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import load_model
from symcal.plots import save_figure
from symcal.sim.simulate import SimulationSettings, simulate_campaign


def main(argv=None):
    args = parse(__doc__, argv, iterations=(int, 60, "largest iteration limit"))
    model = load_model("tx60")
    campaign, truth = simulate_campaign(model, None, SimulationSettings(n_pairs=0, seed=args.seed))
    ident = Identification(model, campaign)
    path = {"unbounded": [], "bounded": []}
    for k in range(0, args.iterations + 1, 2):
        for label, bounded in (("unbounded", False), ("bounded", True)):
            r = ident.solve(SolveOptions(bounded=bounded, reject_outliers=False,
                                         ipopt={"max_iter": k}))
            path[label].append((k, r.parameters["a2"]["identified"], r.parameters["d4"]["identified"]))
    final = {lab: ident.solve(SolveOptions(bounded=b)) for lab, b in (("unbounded", False), ("bounded", True))}
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for ax, (col, name, nominal) in zip(axes, ((1, "a2", 290.0), (2, "d4", 310.0))):
        for label, style, mk in (("unbounded", "-", "o"), ("bounded", "--", "s")):
            it = [p[0] for p in path[label]]
            ax.plot(it, [p[col] for p in path[label]], style, marker=mk, ms=3,
                    color="C3" if label == "unbounded" else "C0",
                    label=f"{label} ({'no bounds' if label == 'unbounded' else 'default bounds'})")
        ax.axhline(nominal, color="0.5", lw=0.8, ls=":", label=f"nominal {nominal:g} mm")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("IPOPT iteration limit")
        ax.set_ylabel(f"identified {name} [mm]")
        ax.set_title(f"{name}", fontsize=10)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 8: point constraints only, the zero-length collapse and the bounds",
                 fontsize=11)
    fig.tight_layout()
    save_figure(fig, Path(args.out) / "fig08_collapse.png")
    for label, r in final.items():
        print(f"{label}: success {r.success} ({r.status}); a2 {r.parameters['a2']['identified']:.3f} mm, "
              f"d4 {r.parameters['d4']['identified']:.3f} mm, at bound: "
              f"{[n for n, p in r.parameters.items() if p['at_bound']]}")
    path["final"] = {lab: {"success": r.success, "status": r.status, "verdict": r.verdict,
                           "a2": r.parameters["a2"]["identified"],
                           "d4": r.parameters["d4"]["identified"]} for lab, r in final.items()}
    (Path(args.out) / "fig08_collapse.json").write_text(json.dumps(path, indent=1))


if __name__ == "__main__":
    main()
