"""Solve speed: symcal (CasADi + IPOPT) against the paper's approach, in one run.

Baseline: ``scipy.optimize.least_squares`` with Levenberg-Marquardt and a
2-point finite-difference Jacobian on the same residuals written in numpy
(the paper's Sec. 4.1: first-order difference quotients). Two numpy
versions are timed: the forward solution pose by pose (as the paper writes
``F_FC(JA, JP)``) and fully vectorised over poses. Every figure is the median
of several runs; the printed ratio is baseline time / symcal time.

    python benchmarks/solve_speed.py [--repeats 5] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
from scipy.optimize import least_squares

from _common import NumpyResiduals, median_time
from symcal.fit import rowfuns
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import load_model
from symcal.sim.simulate import SimulationSettings, simulate_campaign


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    model = load_model("tx60")
    campaign, truth = simulate_campaign(model, None, SimulationSettings(seed=args.seed))
    print(f"campaign: {campaign.n_rows} rows ({len(campaign.point_rows)} point, "
          f"{len(campaign.distance_pairs)} distance pairs), {len(model.identified)} parameters "
          f"+ {3 * len(campaign.sphere_groups)} sphere coordinates")

    with tempfile.TemporaryDirectory() as cold:  # a cold compile cache, measured once
        os.environ["SYMCAL_CACHE"] = cold
        rowfuns._memo.clear()
        t0 = time.perf_counter()
        Identification(model, campaign)
        t_cold = time.perf_counter() - t0
        del os.environ["SYMCAL_CACHE"]
        rowfuns._memo.clear()
    Identification(model, campaign)
    t_build, ident = median_time(lambda: Identification(model, campaign), 3)
    opts = SolveOptions(reject_outliers=False)
    ident.solve(opts)  # creates the IPOPT instance once
    t_ipopt, res = median_time(lambda: ident.solve(opts), args.repeats)
    x_ipopt = np.array(res.x)
    t_exact, res_e = median_time(lambda: ident.solve(SolveOptions(reject_outliers=False,
                                                                  hessian="exact")),
                                 args.repeats)

    rows = [("symcal IPOPT, Gauss-Newton Hessian", t_ipopt, res.solver["iterations"]),
            ("symcal IPOPT, exact Hessian", t_exact, res_e.solver["iterations"])]
    base = {}
    for label, per_pose in (("scipy LM + FD, numpy per pose (paper)", True),
                            ("scipy LM + FD, numpy vectorised", False)):
        fun = NumpyResiduals(ident, per_pose=per_pose)
        # The baseline's residuals are symcal's, to round-off.
        w = ident.weighted_residuals(x_ipopt)
        assert np.allclose(fun(x_ipopt), np.concatenate([w["point"].ravel(), w["distance"]]),
                           rtol=0, atol=1e-8)
        reps = 1 if per_pose else args.repeats  # the per-pose baseline takes about a minute
        t, sol = median_time(lambda fun=fun: least_squares(fun, np.zeros(ident.nx), method="lm",
                                                   jac="2-point", xtol=1e-12, ftol=1e-12), reps)
        dx = np.max(np.abs((sol.x - x_ipopt)[: len(model.identified)] * ident.x_to_file))
        base[label] = t
        rows.append((label + f" (|dev - symcal| <= {dx:.1e})", t, sol.nfev))

    print(f"\nsymcal build (once per campaign structure): {t_build:.3f} s; with a cold compile "
          f"cache (once per model and machine): {t_cold:.2f} s")
    print(f"{'method':<66}{'median [s]':>12}{'iter/nfev':>10}")
    for label, t, it in rows:
        print(f"{label:<66}{t:>12.4f}{it:>10}")
    for label, t in base.items():
        print(f"ratio {label} / symcal GN: {t / t_ipopt:7.1f}x   "
              f"(incl. symcal build: {t / (t_ipopt + t_build):.1f}x)")


if __name__ == "__main__":
    main()
