"""Tracker solve: symcal against scipy's finite-difference least squares on the same rows.

A simulated laser-tracker campaign (the TX60, a 2-target nest, two stations,
60 poses each, noise 0.02 mm + 5 ppm; 30 more poses per station held out):

- **symcal**: ``Identification(model, campaign).solve()`` (the one IPOPT
  identification of every kind: compiled row functions, Gauss-Newton Hessian,
  the stations and targets as nuisance unknowns), build and solve, warm
  compile cache;
- **baseline** (the paper's approach, DESIGN.md): ``scipy.optimize.least_squares``
  (``method="lm"``, 2-point finite differences) on the same weighted residuals
  computed with the plain-numpy FK, the same decision vector and start.

Times are medians, one BLAS thread, the two fits timed alternately (on a
shared machine the load then weighs on both alike: ``--repeats`` rounds of
three symcal fits and one baseline fit); the ratio is baseline / symcal.
Both solutions are scored on the held-out rows: the rms 3-D error of the
predicted target positions, against the truth's own.

    python benchmarks/tracker_speed.py [--repeats 5] [--seed 0]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from symcal.fit.identify import Identification  # noqa: E402
from symcal.fit.tracker_layout import row_sigmas  # noqa: E402
from symcal.fit.tracker_result import _rxyz, instruments_of  # noqa: E402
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
    """The weighted residuals of :class:`Identification` on tracker rows in plain numpy (the
    same decision vector: deviations, then increments of the targets and stations from the
    closed-form start)."""

    def __init__(self, ident, start, options):
        self.ident, self.start, self.tl = ident, start, ident.layout.tracker
        m, c = ident.model, ident.campaign
        self.p0 = params_to_internal(m.nominal_vector(), m.n_joints + 1)
        self.idx, self.scale = m.identified_index, ident.x_to_internal
        self.q = np.radians(c.q)
        self.w = 1.0 / row_sigmas(c.xyz, options)
        self.station, self.target = c.station_target(np.arange(c.n_rows))

    def __call__(self, x):
        ident, tl = self.ident, self.tl
        p = self.p0.copy()
        p[self.idx] += self.scale * x[:ident.nid]
        T = np.asarray(ident.model.base) @ fk_numpy(self.q, p, tool=False)
        out = np.empty((len(self.q), 3))
        for s in tl.stations:
            j = tl.station_cols[s]
            R0, t0 = self.start["stations"][s]
            R = R0 @ _rxyz(1e-3 * x[j:j + 3])
            for t in tl.targets:
                sel = (self.station == s) & (self.target == t)
                o = self.start["targets"][t][0] + x[tl.target_cols[t]:tl.target_cols[t] + 3]
                P = np.einsum("nij,j->ni", T[sel, :3, :3], o) + T[sel, :3, 3]
                out[sel] = P @ R.T + t0 + x[j + 3:j + 6] - ident.campaign.xyz[sel]
        return (out * self.w[:, None]).ravel()


def interleaved(fast, slow, repeats):
    """``(median of fast [s], last fast output, median of slow [s], last slow output)``,
    timed alternately: per round three calls of `fast`, then one of `slow`."""
    import time

    tf, ts, out_f, out_s = [], [], None, None
    for _ in range(max(1, repeats)):
        for _ in range(3):
            t0 = time.perf_counter()
            out_f = fast()
            tf.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        out_s = slow()
        ts.append(time.perf_counter() - t0)
    return float(np.median(tf)), out_f, float(np.median(ts)), out_s


def held_out(model, r_devs, instruments, test):
    return float(np.sqrt(np.mean(tracker_position_errors(model.with_deviations(r_devs),
                                                         instruments, test) ** 2)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-figaroh", action="store_true", help="skip the FIGAROH comparison")
    args = ap.parse_args(argv)
    m, true, train, test, truth = campaign(args.seed)
    Identification(m, train).solve()  # warm the compile cache

    def symcal_fit():
        return Identification(m, train).solve()

    ident = Identification(m, train)
    start = ident.tracker_start()
    fun = NumpyTrackerResiduals(ident, start, SolveOptions())
    x0 = np.zeros(ident.nx)
    t_sym, res, t_base, sol = interleaved(
        symcal_fit, lambda: least_squares(fun, x0, method="lm", jac="2-point", xtol=1e-12,
                                          ftol=1e-12, gtol=1e-10), args.repeats)
    f_sym, f_base = 0.5 * np.sum(fun(np.asarray(res.x)) ** 2), 0.5 * np.sum(sol.fun ** 2)
    dev_base = dict(zip(ident.names, sol.x[:ident.nid] * ident.x_to_file))
    own = float(np.sqrt(np.mean(tracker_position_errors(true, truth, test) ** 2)))
    h_sym = held_out(m, res.deviations(), res.instruments, test)
    h_base = held_out(m, dev_base, instruments_of(ident.layout.tracker, sol.x, start), test)
    print(f"{train.n_rows} tracker rows ({len(train.stations)} stations, {len(train.targets)} "
          f"targets), {ident.nid} parameters + {ident.nx - ident.nid} station/target unknowns; "
          f"{test.n_rows} held-out rows")
    print(f"{'solver':<44}{'time [s]':>10}{'objective':>13}{'held-out rms [mm]':>19}")
    print(f"{'symcal (IPOPT, compiled rows, GN Hessian)':<44}{t_sym:>10.4f}{f_sym:>13.6g}"
          f"{h_sym:>19.5f}   ({res.solver['iterations']} iterations, {res.verdict})")
    print(f"{'scipy least_squares LM + 2-point FD':<44}{t_base:>10.4f}{f_base:>13.6g}"
          f"{h_base:>19.5f}   ({sol.nfev} residual evaluations)")
    print(f"{'the truth (noise floor)':<44}{'':>10}{'':>13}{own:>19.5f}")
    print(f"ratio baseline / symcal: {t_base / t_sym:.1f}x (medians of {3 * args.repeats} and "
          f"{args.repeats} alternating runs; symcal's includes the build)")
    print(f"held-out rms / truth's own: symcal {h_sym / own:.3f}, baseline {h_base / own:.3f}")
    if not args.no_figaroh:
        peer_figaroh(args.repeats, args.seed)


def _panda() -> Path:
    from symcal.cli.demo import data_path
    return data_path("mukca") / "urdf" / "panda.urdf"


PANDA = _panda()


def panda_campaign(seed, work):
    """One station, one target (FIGAROH's native case: a marker's position in the
    instrument's frame, unknown base and tip frames), the truth by yourdfpy on the Panda URDF
    perturbed in its joint origins."""
    import xml.etree.ElementTree as ET

    from symcal.robots.urdf import model_from_urdf, urdf_fk

    rng = np.random.default_rng(seed)
    tree = ET.parse(PANDA)
    for j in tree.getroot().iter("joint"):
        o = j.find("origin")
        if j.get("type") != "revolute" or o is None:
            continue
        for key, sd in (("xyz", 0.3e-3), ("rpy", np.radians(0.05))):
            v = np.array([float(x) for x in o.get(key, "0 0 0").split()]) + rng.normal(0, sd, 3)
            o.set(key, " ".join(repr(float(x)) for x in v))
    bad = work / "perturbed.urdf"
    tree.write(bad)
    nominal, _ = model_from_urdf(PANDA, "panda_link8")
    q = random_joint_angles(nominal, 90, rng)
    st, off = place_stations(1, 2500.0, rng), target_nest(1, rng)
    T = urdf_fk(bad, "panda_link8", q)
    c = tracker_campaign_from_flanges(q, T, st, off, TrackerSettings(), rng)
    (R, t), o = st[0], off[0]
    pred = np.einsum("ij,nj->ni", R, np.einsum("nij,j->ni", T[:, :3, :3], o) + T[:, :3, 3]) + t
    own = float(np.sqrt(np.mean(np.sum((pred[60:] - c.xyz[60:]) ** 2, axis=1))))
    return nominal, c.subset(np.arange(60)), c.subset(np.arange(60, 90)), own


def figaroh_fit(train, work):
    """FIGAROH's own pipeline on the rows: its data file, ``initialize`` (structural base
    parameters, base and tip frames free) and ``solve`` (LM, one round, no outlier removal).
    Returns the fitted calibration and a predictor of positions [mm]."""
    import contextlib
    import io
    import logging
    import re
    import warnings

    import pinocchio as pin
    import yaml
    from figaroh.calibration.base_calibration import BaseCalibration
    from figaroh.calibration.calibration_tools import calc_updated_fkm

    text = PANDA.read_text()
    for tag in ("visual", "collision"):
        text = re.sub(rf"<{tag}\b.*?</{tag}>", "", text, flags=re.S)
    (work / "panda.urdf").write_text(text)
    robot = pin.RobotWrapper.BuildFromURDF(str(work / "panda.urdf"))
    names = [robot.model.names[i] for i in range(1, 8)]
    with open(work / "data.csv", "w") as fh:
        fh.write(",".join(["x1", "y1", "z1"] + names) + "\n")
        for y, qd in zip(train.xyz * 1e-3, np.radians(train.q)):
            fh.write(",".join(repr(float(v)) for v in [*y, *qd]) + "\n")
    cfg = {"schema_version": "2.0", "robot": {"name": "panda"}, "tasks": {"calibration": {
        "enabled": True, "type": "calibration",
        "kinematics": {"base_frame": "universe", "tool_frame": "panda_link8"},
        "measurements": {"markers": [{"measurable_dof": [True] * 3 + [False] * 3}]},
        "parameters": {"calibration_level": "full_params"},
        "data": {"source_file": str(work / "data.csv")}}}}
    (work / "cfg.yaml").write_text(yaml.safe_dump(cfg))
    logging.getLogger("figaroh").setLevel(logging.ERROR)
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")  # and its quality report on stdout
        calib = BaseCalibration(robot, str(work / "cfg.yaml"))
        calib.calib_config["known_baseframe"] = False
        calib.calib_config["known_tipframe"] = False
        calib.initialize()
        calib.solve(max_iterations=1, enable_logging=False)
    cc = calib.calib_config

    def predict(test):
        q = np.zeros((test.n_rows, robot.model.nq))
        q[:, cc["config_idx"]] = np.radians(test.q)
        P = calc_updated_fkm(robot.model, robot.data, calib.var_, q, dict(cc, NbSample=len(q)))
        return P.reshape(3, len(q)).T * 1e3
    return calib, predict


def peer_figaroh(repeats, seed):
    """symcal against FIGAROH on the same Panda tracker rows (if FIGAROH is installed)."""
    import tempfile

    try:
        import figaroh  # noqa: F401
        import pinocchio  # noqa: F401
    except ImportError as exc:
        print(f"FIGAROH comparison skipped ({exc}): pip install \"symcal[peers]\"")
        return
    work = Path(tempfile.mkdtemp(prefix="tracker_figaroh_"))
    nominal, train, test, own = panda_campaign(seed, work)
    Identification(nominal, train).solve()  # warm the compile cache
    t_sym, r, t_fig, (calib, predict) = interleaved(
        lambda: Identification(nominal, train).solve(), lambda: figaroh_fit(train, work), repeats)
    h_sym = held_out(nominal, r.deviations(), r.instruments, test)
    h_fig = float(np.sqrt(np.mean(np.sum((predict(test) - test.xyz) ** 2, axis=1))))
    print(f"\nPanda (truth by yourdfpy, URDF perturbed), {train.n_rows} tracker rows, one "
          f"station, one target; {test.n_rows} held-out rows")
    print(f"{'fit':<44}{'time [s]':>10}{'parameters':>12}{'held-out rms [mm]':>19}")
    print(f"{'symcal (build + solve)':<44}{t_sym:>10.4f}{len(r.parameters):>12}{h_sym:>19.5f}"
          f"   ({r.verdict})")
    print(f"{'FIGAROH (initialize + solve, LM)':<44}{t_fig:>10.4f}"
          f"{len(calib.calib_config['param_name']):>12}{h_fig:>19.5f}"
          "   (its parameters include the base and tip frames)")
    print(f"{'the truth (noise floor)':<44}{'':>10}{'':>12}{own:>19.5f}")
    print(f"ratio FIGAROH / symcal: {t_fig / t_sym:.1f}x; held-out rms / truth's own: symcal "
          f"{h_sym / own:.3f}, FIGAROH {h_fig / own:.3f}")


if __name__ == "__main__":
    main()
