"""Figs. 13 and 14: the verification protocols before and after calibration (simulation).

The paper's setting, the true robot deviating by Table 2, centring noise
0.02 mm: calibrate, then run the gauge moves (50, 80-440 mm, Fig. 13) and
the configuration test (10 tool poses, each in every IK branch, Fig. 14) on
the true robot, commanded with the nominal model (before) and the calibrated
one (after). The paper measured 2.05 -> 0.24 mm and 1.637 -> 0.139 mm on its
real TX60; see the error budget for the gap.

    python studies/fig13_fig14_verify.py [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

from _common import parse
from symcal.fit.identify import identify
from symcal.kinematics.model_toml import load_model
from symcal.plots import verify_figure
from symcal.sim.simulate import SimulationSettings, simulate_campaign
from symcal.use.verify import verify_parameters

PAPER = {"gauge_before_mm": 2.05, "gauge_after_mm": 0.24, "scatter_before_mm": 1.637,
         "scatter_after_mm": 0.139}


def main(argv=None):
    args = parse(__doc__, argv)
    model = load_model("tx60")
    campaign, truth = simulate_campaign(model, None, SimulationSettings(seed=args.seed))
    r = identify(model, campaign)
    p_true = truth.parameters(model)
    before = verify_parameters(model, model.nominal_vector(), p_true)
    after = verify_parameters(model, model.with_deviations(r.deviations()).nominal_vector(),
                              p_true)
    out = {"paper": PAPER, "verdict": r.verdict,
           "gauge_before_mm": before["gauge"]["mean_mm"], "gauge_after_mm": after["gauge"]["mean_mm"],
           "scatter_before_mm": before["configuration"]["mean_mm"],
           "scatter_after_mm": after["configuration"]["mean_mm"],
           "before": before, "after": after}
    verify_figure(before, after, Path(args.out) / "fig13_fig14_verify.png")
    (Path(args.out) / "fig13_fig14_verify.json").write_text(json.dumps(out, indent=1) + "\n")
    print(f"gauge moves: {out['gauge_before_mm']:.3f} -> {out['gauge_after_mm'] * 1e3:.1f} µm "
          f"(paper 2.05 -> 0.24 mm); configuration scatter {out['scatter_before_mm']:.3f} -> "
          f"{out['scatter_after_mm'] * 1e3:.1f} µm (paper 1.637 -> 0.139 mm)")


if __name__ == "__main__":
    main()
