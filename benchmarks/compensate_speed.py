"""Compensation speed: ``symcal compensate`` (all branches refined on the calibrated model)
against scipy least squares with finite differences, in one run.

Targets: random reachable tool poses of the TX60; the calibrated model is the
nominal plus the paper's Table 2 deviations. symcal solves every closed-form
branch of every target, refines all of them on the calibrated parameters and
picks the one nearest the previous target (``--branch nearest``). The
baseline refines, for each target, one branch with
``scipy.optimize.least_squares`` (LM, 2-point finite differences, numpy FK)
from the same closed-form start: the paper's approach to its inverse
solution. Rates are medians of several runs, in targets per second.

    python benchmarks/compensate_speed.py [--targets 2000] [--baseline 100] [--repeats 5]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import least_squares

from _common import median_time
from ik_speed import pose_residual
from symcal.kinematics.chain import Chain
from symcal.use.compensate import Targets, compensate
from symcal.kinematics.ik import IK
from symcal.kinematics.model_toml import load_model
from symcal.kinematics.reference import link_transforms
from symcal.sim.truth import paper_deviations


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--targets", type=int, default=2000)
    ap.add_argument("--baseline", type=int, default=100, help="targets for the baseline")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    model = load_model("tx60")
    cal = model.with_deviations(paper_deviations())
    chain = Chain(model)
    ik = IK(chain)
    rng = np.random.default_rng(0)
    q = rng.uniform(0.8 * model.limits[:, 0], 0.8 * model.limits[:, 1], (args.targets, 6))
    T = chain.tool_pose(q, cal.nominal_vector())
    targets = Targets(T, np.full((len(T), 6), np.nan), np.arange(len(T)), "rpy", "bench")
    compensate(model, cal, Targets(T[:2], targets.q_ref[:2], targets.line[:2], "rpy", "w"), ik=ik)
    t, out = median_time(lambda: compensate(model, cal, targets, ik=ik), args.repeats)
    ok = [r for r in out["rows"] if r["ok"]]
    worst = max(r["error_mm"] for r in ok)
    print(f"symcal compensate: {args.targets} targets, all 8 branches refined, {len(ok)} "
          f"reached, in {t:.3f} s = {args.targets / t:,.0f} targets/s; worst residual "
          f"{worst:.1e} mm")
    p_int = chain.internal(cal.nominal_vector())
    T_tool = link_transforms(np.zeros(1), *p_int.reshape(7, 5)[6])[0]
    q0 = ik.nominal_flange(T[: args.baseline] @ np.linalg.inv(T_tool))
    starts = [next((q0[i, k] for k in range(8) if np.all(np.isfinite(q0[i, k]))), None)
              for i in range(args.baseline)]

    def baseline():
        n = 0
        for i, s in enumerate(starts):
            if s is None:
                continue
            sol = least_squares(pose_residual, s, args=(T[i], p_int), method="lm", jac="2-point",
                                xtol=1e-15, ftol=1e-15, gtol=1e-15)
            n += np.max(np.abs(sol.fun)) < 1e-8
        return n

    t_b, n_b = median_time(baseline, max(1, args.repeats // 2))
    print(f"baseline scipy LM + FD, numpy FK, one branch per target: {args.baseline} targets "
          f"({n_b} converged) in {t_b:.3f} s = {args.baseline / t_b:,.0f} targets/s")
    print(f"ratio symcal / baseline: {(args.targets / t) / (args.baseline / t_b):.1f}x "
          "(symcal refines all 8 branches, the baseline one)")


if __name__ == "__main__":
    main()
