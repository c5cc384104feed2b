"""Analysis speed: ``analyze_campaign`` on the paper-size campaign, in process.

Baseline in the same run: the identification Jacobian by 2-point finite
differences on the numpy residuals (the paper's difference quotients), then
the same SVD. Medians of several runs; the acceptance is < 1 s for symcal.

    python benchmarks/analysis_speed.py [--repeats 5]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize._numdiff import approx_derivative

from _common import NumpyResiduals, median_time
from symcal.analysis.identifiability import analyze_campaign, eliminate_nuisance, scale_columns, spectrum
from symcal.fit.identify import Identification
from symcal.kinematics.model_toml import load_model
from symcal.sim.simulate import SimulationSettings, simulate_campaign


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    model = load_model("tx60")
    campaign, _ = simulate_campaign(model, None, SimulationSettings(seed=0))
    analyze_campaign(model, campaign)  # warm the compile cache and imports
    t, a = median_time(lambda: analyze_campaign(model, campaign), args.repeats)
    print(f"symcal analyze_campaign: {campaign.n_rows} rows, {a['n_parameters']} parameters: "
          f"{t:.3f} s (median of {args.repeats}); rank {a['rank']}, condition "
          f"{a['condition_number']:.4g}")

    ident = Identification(model, campaign)
    fun = NumpyResiduals(ident)

    def baseline():
        J = approx_derivative(fun, np.zeros(ident.nx), method="2-point")
        J[:, : ident.nid] /= ident.x_to_file
        Js, _ = scale_columns(eliminate_nuisance(J, ident.nid), "norm")
        return spectrum(Js)

    tb, (s, rank, cond, _) = median_time(baseline, args.repeats)
    print(f"baseline FD Jacobian (numpy) + SVD only: {tb:.3f} s; rank {rank}, condition {cond:.4g}")
    print(f"ratio baseline / symcal: {tb / t:.2f}x (symcal also computes base parameters, "
          "observability, covariance and the tool-position std over 500 poses)")
    print(f"acceptance < 1 s: {'yes' if t < 1.0 else 'NO'}")


if __name__ == "__main__":
    main()
