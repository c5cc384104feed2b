"""symcal against a peer toolbox, FIGAROH (LAAS), on the same held-out rows of every MUKCa robot.

For every robot of ``--data`` (``robots.csv`` beside it names the nominal
URDF), on the same 70/30 splits of every socket (``--seeds``), three fits on
the training rows, each scored on the test rows by one function (the MUKCa
README's criteria: held-out consistency RMS and spacing error, mm):

- **symcal**: the default ``solve`` (evidence prior, outlier rejection);
- **symcal auto** (a line under each robot's row): ``solve --nongeometric
  auto``, the joint-error terms (harmonics, gravity compliance) chosen by the
  evidence; its time includes every candidate it compares;
- **FIGAROH**: its ``full_params`` model (6 placement offsets per joint,
  additive roll-pitch-yaw, pinocchio FK through ``calc_updated_fkm``), its
  structural parameter selection (``calculate_base_kinematics_regressor``)
  and its solver (``scipy.optimize.least_squares``, method ``lm``, as
  ``BaseCalibration`` calls it);
- **FIGAROH MAP**: its ``map`` estimation: every joint parameter of the
  level, a Gaussian prior of its default sizes per group
  (``estimation.DEFAULT_PRIORS`` and ``prior_std``; weights noise / size),
  the noise estimated from a free fit, as ``estimation.configure`` does.

What was set up here, and why (FIGAROH has no measurement type for an
unknown fixed point):
- a small subclass of ``BaseCalibration`` adds the socket centres (3
  unknowns each, started at the nominal FK mean) and the spacing residuals;
  its cost is symcal's: contact rows over symcal's contact sigma of the same
  fit, spacings over the same spacing sigma (0.01 mm). Everything else is
  FIGAROH's code;
- the base frame is known (the sockets absorb its translation), the tip
  (``ball_link``) offset is estimated (FIGAROH's ``pEE`` parameters);
- FIGAROH's outlier exclusion works on its pose residuals, which this
  set-up does not have: FIGAROH fits every training row, symcal rejects
  improbable rows (panda_2 and panda_4 are raw, with outliers);
- FIGAROH's loader needs the meshes: ``<visual>`` and ``<collision>`` are
  stripped from a copy of the URDF;
- with free socket centres the world rotation is unobservable: FIGAROH's
  structural selection, made for targets known in the base frame, keeps
  three parameters along it (LM's damping holds them). symcal eliminates
  the centres and drops those directions when it imports the URDF.

Times are wall times of each tool's fit alone (symcal: build + solve with a
warm compile cache; FIGAROH: parameter selection + solve), one BLAS thread
each, medians over the seeds; the ratio is FIGAROH / symcal.

FIGAROH and pinocchio are optional (``pip install "symcal[peers]"``); without
them this explains itself and exits 0.

    python benchmarks/peer_figaroh.py [--data ../shared/data/mukca/data] [--seeds 2]
        [--robots panda_3,panda_7]
"""

from __future__ import annotations

import argparse
import csv
import re
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
M_TO_MM = 1000.0


def _peers():
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import pinocchio  # noqa: F401
            from figaroh.calibration.base_calibration import BaseCalibration  # noqa: F401
        return True
    except ImportError as exc:
        print(f"FIGAROH or pinocchio is not installed ({exc}): this benchmark compares symcal "
              "with FIGAROH's geometric calibration on the same held-out rows. Install them "
              "with  pip install \"symcal[peers]\"  and run it again.")
        return False


def scores(x_mm, groups, spacings) -> tuple:
    """Held-out consistency RMS and mean spacing error [mm] of contact points `x_mm`."""
    means, sq = {}, []
    for g in dict.fromkeys(groups):
        sel = groups == g
        means[g] = x_mm[sel].mean(axis=0)
        sq.append(np.sum((x_mm[sel] - means[g]) ** 2, axis=1))
    errs = [abs(np.linalg.norm(means[a] - means[b]) - L) for a, b, L in spacings
            if a in means and b in means]
    return float(np.sqrt(np.concatenate(sq).mean())), float(np.mean(errs)) if errs else None


def stripped_urdf(path: Path, folder: Path) -> Path:
    text = path.read_text()
    for tag in ("visual", "collision"):
        text = re.sub(rf"<{tag}\b.*?</{tag}>", "", text, flags=re.S)
    out = folder / path.name
    out.write_text(text)
    return out


class FigarohSockets:
    """FIGAROH's ``full_params`` calibration with free socket centres and spacings."""

    def __init__(self, urdf: Path, workdir: Path):
        import yaml
        import pinocchio as pin
        from figaroh.calibration.base_calibration import BaseCalibration

        self.pin = pin
        self.robot = pin.RobotWrapper.BuildFromURDF(str(urdf))
        config = {"schema_version": "2.0", "robot": {"name": urdf.stem},
                  "tasks": {"calibration": {
                      "enabled": True, "type": "calibration",
                      "kinematics": {"base_frame": "universe", "tool_frame": "ball_link"},
                      "measurements": {"markers": [{"measurable_dof": [True] * 3 + [False] * 3}]},
                      "parameters": {"calibration_level": "full_params"},
                      "data": {"source_file": str(workdir / "unused.csv")}}}}
        cfg_path = workdir / f"{urdf.stem}_figaroh.yaml"
        cfg_path.write_text(yaml.safe_dump(config))
        outer = self

        class Calibration(BaseCalibration):
            def cost_function(self, var):
                return outer.residuals(var)

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.calib = Calibration(self.robot, str(cfg_path))
        cfg = self.calib.calib_config
        cfg["known_baseframe"], cfg["known_tipframe"] = True, False
        self.template = dict(cfg)
        self.n_joints = len(cfg["config_idx"])

    def _q(self, q_deg):
        q = np.zeros((len(q_deg), self.robot.model.nq))
        q[:, self.template["config_idx"]] = np.radians(q_deg)
        return q

    def fk_mm(self, var_p, q):
        from figaroh.calibration.calibration_tools import calc_updated_fkm

        P = calc_updated_fkm(self.robot.model, self.robot.data, var_p, q,
                             dict(self.cfg, NbSample=len(q)))
        return P.reshape(3, len(q)).T * M_TO_MM

    def residuals(self, var):
        p, C = var[: self.n_p], var[self.n_p:].reshape(-1, 3)
        x = self.fk_mm(p, self.q_train)
        r_c = ((x - C[self.g_idx]) / self.sigma_c).ravel()
        r_s = [(L - np.linalg.norm(C[a] - C[b])) / self.sigma_s for a, b, L in self.sp_idx]
        return np.concatenate([r_c, np.asarray(r_s, float)])

    def fit(self, train, sigma_c, sigma_s, prior: bool):
        """Fit on `train` (a symcal Campaign); returns the parameter vector [FIGAROH units]."""
        from scipy.optimize import least_squares
        from figaroh.calibration import estimation
        from figaroh.calibration.calibration_tools import calculate_base_kinematics_regressor

        cfg = dict(self.template, param_name=[])
        cfg["calib_model"] = "full_params"
        self.cfg = self.calib.calib_config = cfg
        rows = train.kind == "contact"
        self.q_train = self._q(train.q[rows])
        cfg["NbSample"] = len(self.q_train)
        groups = train.group[rows]
        names = list(dict.fromkeys(groups))
        gi = {g: k for k, g in enumerate(names)}
        self.g_idx = np.array([gi[g] for g in groups])
        self.sp_idx = [(gi[a], gi[b], L) for _, a, b, L in train.spacing_pairs()]
        self.sigma_c, self.sigma_s = sigma_c, sigma_s
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if prior:  # estimation "map": every joint parameter, FIGAROH's default sizes
                cfg["param_name"] = list(estimation.joint_candidates(self.robot.model, cfg))
            else:  # structural base parameters (FIGAROH's default selection)
                calculate_base_kinematics_regressor(self.q_train, self.robot.model,
                                                    self.robot.data, cfg, tol_qr=1e-6)
            from figaroh.calibration.parameter import add_pee_name

            add_pee_name(cfg)
            cfg["param_name"] = [n for n in cfg["param_name"]
                                 if not n.startswith("phiEE")]  # a ball: position only
        self.n_p = len(cfg["param_name"])
        x0_p = np.zeros(self.n_p)
        C0 = np.array([self.fk_mm(x0_p, self.q_train)[self.g_idx == k].mean(axis=0)
                       for k in range(len(names))])
        x0 = np.concatenate([x0_p, C0.ravel()])
        fun = self.residuals
        if prior:
            free = least_squares(fun, x0, method="lm", max_nfev=2000)
            n_meas = 3 * int(rows.sum())
            noise = float(np.sqrt(np.sum(free.fun[:n_meas] ** 2) / max(1, n_meas - self.n_p)))
            sd = estimation.prior_std(cfg["param_name"], self.robot.model,
                                      dict(estimation.DEFAULT_PRIORS))
            w = np.where(np.isfinite(sd), noise / sd, 0.0)

            def fun(var):  # BaseCalibration._objective: residuals plus w * var
                return np.append(self.residuals(var), w * var[: self.n_p])
        sol = least_squares(fun, x0, method="lm", max_nfev=2000)
        return sol.x[: self.n_p], dict(names=cfg["param_name"], nfev=sol.nfev,
                                       success=bool(sol.success))

    def predict_mm(self, var_p, test):
        rows = test.kind == "contact"
        return self.fk_mm(var_p, self._q(test.q[rows]))


HEAD = (f"{'robot':<20}{'consistency symcal / FIGAROH / MAP [mm]':>42}"
        f"{'spacing error symcal / FIGAROH / MAP [mm]':>44}"
        f"{'fit [s] symcal / FIGAROH / MAP':>34}{'speed-up':>16}")


def _row(row) -> str:
    s, f, m = row["symcal"], row["figaroh"], row["figaroh_map"]
    return (f"{row['robot']:<20}{s[0]:>20.4f} / {f[0]:.4f} / {m[0]:.4f}"
            f"{s[1]:>22.4f} / {f[1]:.4f} / {m[1]:.4f}"
            f"{s[2]:>14.3f} / {f[2]:.3f} / {m[2]:.3f}"
            f"{f[2] / s[2]:>8.1f}x / {m[2] / s[2]:.1f}x")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(SHARED / "data"))
    ap.add_argument("--seeds", type=int, default=2,
                    help="70/30 splits per robot (default 2: FIGAROH's fits take minutes on "
                         "the larger robots)")
    ap.add_argument("--robots", default="", help="comma-separated robot folders (default: all)")
    args = ap.parse_args(argv)
    if not _peers():
        return 0
    from threadpoolctl import threadpool_limits

    from symcal.kinematics.chain import Chain
    from symcal.use.evaluate import split_campaign
    from symcal.fit.identify import Identification, SolveOptions
    from symcal.measurements.importers.mukca import campaign_from_mukca
    from symcal.robots.urdf import model_from_urdf
    from symcal.analysis.nongeometric import solve_nongeometric
    from symcal.analysis.selection import select_identified

    data = Path(args.data)
    table = {}
    with open(data.parent / "robots.csv", newline="") as fh:
        table = {r["robot"]: r["nominal_urdf"] for r in csv.DictReader(fh)}
    robots = [r for r in (args.robots.split(",") if args.robots else sorted(table))
              if (data / r).is_dir()]
    work = Path(tempfile.mkdtemp(prefix="peer_figaroh_"))
    rows_out = []
    with threadpool_limits(1):
        for robot in robots:
            urdf = data.parent / table[robot]
            model, _ = select_identified(model_from_urdf(urdf, "ball_link")[0])
            campaign, _ = campaign_from_mukca(data / robot, 50.0)
            peer = FigarohSockets(stripped_urdf(urdf, work), work)
            acc = {k: [] for k in ("symcal", "figaroh", "figaroh_map", "symcal_auto")}
            chosen = []
            times = {k: [] for k in acc}
            Identification(model, campaign).solve()  # warm the compile cache
            for seed in range(args.seeds):
                train, test = split_campaign(campaign, 0.7, seed)
                rows = test.kind == "contact"
                groups, spacings = test.group[rows], [(a, b, L) for _, a, b, L in
                                                      test.spacing_pairs()]
                t0 = time.perf_counter()
                r = Identification(model, train).solve(SolveOptions())
                times["symcal"].append(time.perf_counter() - t0)
                T = Chain(model.with_deviations(r.deviations())).tool_pose(test.q[rows])
                acc["symcal"].append(scores(T[:, :3, 3], groups, spacings))
                sigma_c, sigma_s = r.solver["sigma_contact_mm"], r.solver["sigma_spacing_mm"]
                # symcal beyond geometry: joint-error terms chosen by the evidence
                t0 = time.perf_counter()
                m_auto, r_auto = solve_nongeometric(model, train, SolveOptions(), "auto")
                times["symcal_auto"].append(time.perf_counter() - t0)
                chosen.append(r_auto.solver["nongeometric"]["chosen"])
                T = Chain(m_auto.with_deviations(r_auto.deviations())).tool_pose(test.q[rows])
                acc["symcal_auto"].append(scores(T[:, :3, 3], groups, spacings))
                for key, prior in (("figaroh", False), ("figaroh_map", True)):
                    t0 = time.perf_counter()
                    p, _ = peer.fit(train, sigma_c, sigma_s, prior)
                    times[key].append(time.perf_counter() - t0)
                    acc[key].append(scores(peer.predict_mm(p, test), groups, spacings))
            row = {"robot": robot}
            for k in acc:
                c = np.array([a[0] for a in acc[k]])
                s = [a[1] for a in acc[k] if a[1] is not None]
                row[k] = (float(c.mean()), float(np.mean(s)) if s else float("nan"),
                          statistics.median(times[k]))
            if not rows_out:
                print(HEAD, flush=True)
            rows_out.append(row)
            print(_row(row), flush=True)
            a = row["symcal_auto"]
            print(f"{'':<20}symcal --nongeometric auto: consistency {a[0]:.4f} mm, spacing "
                  f"error {a[1]:.4f} mm, fit {a[2]:.2f} s (chose {', '.join(chosen)})",
                  flush=True)
    for k in ("symcal", "figaroh", "figaroh_map", "symcal_auto"):
        print(f"mean {k:<12} consistency {np.mean([r[k][0] for r in rows_out]):.4f} mm, "
              f"spacing error {np.nanmean([r[k][1] for r in rows_out]):.4f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
