"""Tracker solve: symcal against scipy's finite-difference least squares on the same rows.

A simulated laser-tracker campaign (the TX60, a 2-target nest, two stations,
60 poses each, noise 0.02 mm + 5 ppm; 30 more poses per station held out):

- **symcal**: ``TrackerIdentification(model, campaign).solve()`` (compiled
  row functions with their analytic Jacobian, Levenberg-Marquardt), build and
  solve, warm compile cache;
- **baseline** (the paper's approach, DESIGN.md): ``scipy.optimize.least_squares``
  (``method="lm"``, 2-point finite differences) on the same weighted residuals
  computed with the plain-numpy FK, the same decision vector and start.

Times are medians over ``--repeats`` runs, one BLAS thread; the ratio is
baseline / symcal. Both solutions are scored on the held-out rows: the rms 3-D
error of the predicted target positions, against the truth's own.

    python benchmarks/tracker_speed.py [--repeats 5] [--seed 0]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from _common import median_time  # noqa: E402
from symcal.fit.tracker import TrackerIdentification, row_sigmas  # noqa: E402
from symcal.fit.tracker_result import _rxyz  # noqa: E402
from symcal.fit.options import SolveOptions  # noqa: E402
from symcal.kinematics.chain import Chain, params_to_internal  # noqa: E402
from symcal.kinematics.model_toml import load_model  # noqa: E402
from symcal.kinematics.reference import fk_numpy  # noqa: E402
from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,  # noqa: E402
                                target_nest, tracker_campaign_from_flanges)
from symcal.sim.truth import random_deviations  # noqa: E402
from symcal.use.tracker_eval import tracker_position_errors  # noqa: E402


def campaign(seed, n_st=2, n_tg=2, per=90, train=60):
    m = load_model("tx60")
    true = m.with_deviations(random_deviations(m, np.random.default_rng(seed)))
    rng = np.random.default_rng(seed + 1)
    q = random_joint_angles(m, per * n_st, rng)
    st, off = place_stations(n_st, 2500.0, rng), target_nest(n_tg, rng)
    c = tracker_campaign_from_flanges(q, Chain(true).flange_pose(q), st, off, TrackerSettings(),
                                      rng, station_of=np.repeat(np.arange(n_st), per))
    keep = (np.arange(c.n_rows) // n_tg) % per < train
    truth = {"stations": {f"S{k + 1}": {"rotation": R, "translation_mm": t}
                          for k, (R, t) in enumerate(st)},
             "targets": {f"T{j + 1}": {"offset_mm": o} for j, o in enumerate(off)}}
    return m, true, c.subset(np.flatnonzero(keep)), c.subset(np.flatnonzero(~keep)), truth


class NumpyTrackerResiduals:
    """The weighted residuals of :class:`TrackerIdentification` in plain numpy (same x)."""

    def __init__(self, ident, start, options):
        self.ident, self.start = ident, start
        m, c = ident.model, ident.campaign
        self.p0 = params_to_internal(m.nominal_vector(), m.n_joints + 1)
        self.idx, self.scale = m.identified_index, ident.x_to_internal
        self.q = np.radians(c.q)
        self.w = 1.0 / row_sigmas(c.xyz, options)
        self.station, self.target = c.station_target(np.arange(c.n_rows))

    def __call__(self, x):
        ident = self.ident
        p = self.p0.copy()
        p[self.idx] += self.scale * x[:ident.nid]
        T = np.asarray(ident.model.base) @ fk_numpy(self.q, p, tool=False)
        out = np.empty((len(self.q), 3))
        for s in ident.stations:
            j = ident.station_cols[s]
            R0, t0 = self.start["stations"][s]
            R = R0 @ _rxyz(1e-3 * x[j:j + 3])
            for t in ident.targets:
                sel = (self.station == s) & (self.target == t)
                o = x[ident.target_cols[t]:ident.target_cols[t] + 3]
                P = np.einsum("nij,j->ni", T[sel, :3, :3], o) + T[sel, :3, 3]
                out[sel] = P @ R.T + t0 + x[j + 3:j + 6] - ident.campaign.xyz[sel]
        return (out * self.w[:, None]).ravel()


def held_out(model, r_devs, instruments, test):
    return float(np.sqrt(np.mean(tracker_position_errors(model.with_deviations(r_devs),
                                                         instruments, test) ** 2)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    m, true, train, test, truth = campaign(args.seed)
    TrackerIdentification(m, train).solve()  # warm the compile cache

    def symcal_fit():
        return TrackerIdentification(m, train).solve()

    t_sym, res = median_time(symcal_fit, args.repeats)
    ident = TrackerIdentification(m, train)
    start = ident.start()
    fun = NumpyTrackerResiduals(ident, start, SolveOptions())
    x0 = np.zeros(ident.nx)
    for t in ident.targets:
        x0[ident.target_cols[t]:ident.target_cols[t] + 3] = start["targets"][t][0]
    t_base, sol = median_time(lambda: least_squares(fun, x0, method="lm", jac="2-point",
                                                    xtol=1e-12, ftol=1e-12, gtol=1e-10),
                              max(1, args.repeats // 2 + 1))
    f_sym, f_base = 0.5 * np.sum(fun(np.asarray(res.x)) ** 2), 0.5 * np.sum(sol.fun ** 2)
    from symcal.fit.tracker_result import instruments_of
    dev_base = dict(zip(ident.names, sol.x[:ident.nid] * ident.x_to_file))
    own = float(np.sqrt(np.mean(tracker_position_errors(true, truth, test) ** 2)))
    h_sym = held_out(m, res.deviations(), res.instruments, test)
    h_base = held_out(m, dev_base, instruments_of(ident, sol.x, start), test)
    print(f"{train.n_rows} tracker rows ({len(train.stations)} stations, {len(train.targets)} "
          f"targets), {ident.nid} parameters + {ident.nx - ident.nid} station/target unknowns; "
          f"{test.n_rows} held-out rows")
    print(f"{'solver':<44}{'time [s]':>10}{'objective':>13}{'held-out rms [mm]':>19}")
    print(f"{'symcal (compiled rows, analytic Jacobian)':<44}{t_sym:>10.4f}{f_sym:>13.6g}"
          f"{h_sym:>19.5f}   ({res.solver['iterations']} iterations, {res.verdict})")
    print(f"{'scipy least_squares LM + 2-point FD':<44}{t_base:>10.4f}{f_base:>13.6g}"
          f"{h_base:>19.5f}   ({sol.nfev} residual evaluations)")
    print(f"{'the truth (noise floor)':<44}{'':>10}{'':>13}{own:>19.5f}")
    print(f"ratio baseline / symcal: {t_base / t_sym:.1f}x (median of {args.repeats} runs; "
          f"symcal's includes the build)")
    print(f"held-out rms / truth's own: symcal {h_sym / own:.3f}, baseline {h_base / own:.3f}")


if __name__ == "__main__":
    main()
