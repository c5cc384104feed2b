"""IK speed: all branches, closed form + batched Gauss-Newton on actual parameters.

Baseline in the same run: ``scipy.optimize.least_squares`` (LM, 2-point finite
differences) on the same 6-vector pose error with numpy forward kinematics,
one branch at a time, from the same closed-form start. Rates are medians of
several runs, in refined (converged) branch solutions per second.

    python benchmarks/ik_speed.py [--targets 500] [--repeats 5]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import least_squares

from _common import median_time
from symcal.kinematics.chain import Chain
from symcal.kinematics.ik import IK
from symcal.kinematics.model_toml import load_model
from symcal.kinematics.reference import fk_numpy
from symcal.sim.truth import paper_deviations


def pose_residual(q, T_target, p_int):
    T = fk_numpy(q[None], p_int)[0]
    E = T_target[:3, :3].T @ T[:3, :3]
    rot = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    return np.concatenate([T[:3, 3] - T_target[:3, 3], 100.0 * rot])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--targets", type=int, default=500)
    ap.add_argument("--baseline", type=int, default=200, help="branch solutions for the baseline")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    model = load_model("tx60")
    chain = Chain(model)
    ik = IK(chain)
    p_true = model.with_deviations(paper_deviations()).nominal_vector()
    rng = np.random.default_rng(0)
    lim = model.limits
    q = rng.uniform(0.8 * lim[:, 0], 0.8 * lim[:, 1], (args.targets, 6))
    T = chain.tool_pose(q, p_true)
    ik.solve(T[:2], p_true)  # warm-up
    t, res = median_time(lambda: ik.solve(T, p_true), args.repeats)
    n_ok = int(res.ok.sum())
    worst = float(np.nanmax(res.position_error[res.ok]))
    rate = n_ok / t
    print(f"symcal IK: {args.targets} targets, {n_ok} refined branch solutions in {t:.3f} s "
          f"(median of {args.repeats}) = {rate:,.0f} solutions/s; worst position error "
          f"{worst:.1e} mm, rotation {np.nanmax(res.rotation_error[res.ok]):.1e} rad")

    # Baseline: the same refinement, one branch at a time, numpy FK + FD LM.
    p_int = chain.internal(p_true)
    from symcal.kinematics.reference import link_transforms
    T_tool = link_transforms(np.zeros(1), *p_int.reshape(7, 5)[6])[0]
    q0 = ik.nominal_flange(T @ np.linalg.inv(T_tool))  # (N, 8, 6) rad
    jobs = [(i, k) for i in range(args.targets) for k in range(8) if np.all(np.isfinite(q0[i, k]))]
    jobs = jobs[: args.baseline]

    def baseline():
        ok = 0
        for i, k in jobs:
            sol = least_squares(pose_residual, q0[i, k], args=(T[i], p_int), method="lm",
                                jac="2-point", xtol=1e-15, ftol=1e-15, gtol=1e-15)
            ok += np.max(np.abs(sol.fun)) < 1e-8
        return ok

    t_b, ok_b = median_time(baseline, max(1, args.repeats // 2))
    rate_b = len(jobs) / t_b
    print(f"baseline scipy LM + FD, numpy FK: {len(jobs)} branch solutions ({ok_b} to 1e-8) in "
          f"{t_b:.3f} s = {rate_b:,.0f} solutions/s")
    print(f"ratio symcal / baseline: {rate / rate_b:.1f}x")


if __name__ == "__main__":
    main()
