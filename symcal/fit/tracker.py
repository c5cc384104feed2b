"""Identification from an external instrument's rows (``tracker``, ``tracker_pose``).

``TrackerIdentification(model, campaign).solve(options) -> Result``.

Decision vector: the identified deviations (mm, mrad), then every target's
offset on the flange (mm; a pose target also its orientation, mrad), then
every station's increment from its closed-form start (mrad, mm). The
stations and targets are nuisance unknowns: the analysis eliminates them
(:func:`symcal.fit.information.eliminate_nuisance`, the Schur complement),
like the sphere and socket centres. The residuals and their Jacobian come
from one compiled row function per kind (:mod:`symcal.fit.tracker_rows`)
mapped over the rows of every (station, target) group; the bounded
least-squares problem (with the model's declared prior on the deviations as
pseudo-rows, if it has one: the evidence does not rescale it for these rows)
is solved by a projected Levenberg-Marquardt (:func:`levenberg_marquardt`)
with that analytic Jacobian, in rounds that reject improbable rows.

What these rows cannot see, by structure: the base transform and ``theta1,
d1`` (each station's frame absorbs them), and the last joint's and the tool's
parameters (each target's offset absorbs them, a position target as a point,
a pose target as a frame): they are left out of the identified set, with a
warning naming them.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from ..kinematics.chain import Chain
from ..kinematics.model import KINDS as MDH_KINDS
from ..measurements.tracker import initial_tracker_frames, rotation_from_quaternion
from .options import SolveOptions
from .rowfuns import decision_units
from .tracker_rows import RESIDUAL_DIM, STATION_DIM, TARGET_DIM, tracker_rows
from .tracker_result import tracker_result

__all__ = ["TrackerIdentification", "absorbed_parameters", "row_sigmas"]


def absorbed_parameters(model) -> list[str]:
    """Parameters an instrument's rows cannot see whatever the poses: ``theta1, d1`` (the
    station absorbs the base and what commutes with joint 1's motion), the last joint's and
    the tool's (the target absorbs them). A prismatic joint 1 sets a direction, not a line:
    the translations ``a1`` and, before a revolute joint 2, ``d2`` commute with it too."""
    n = model.n_joints
    out = ["theta1", "d1"]
    if model.is_prismatic(1):
        out += ["a1"] + (["d2"] if n > 1 and not model.is_prismatic(2) else [])
    return out + [f"{k}{i}" for i in (n, n + 1) for k in MDH_KINDS]


def row_sigmas(xyz, options: SolveOptions) -> np.ndarray:
    """The position sigma [mm] of rows measured at `xyz` (m, 3) [mm]: ``a + b * distance``
    from the instrument (its accuracy as data sheets give it)."""
    dist = np.linalg.norm(xyz, axis=1)
    return options.sigma_tracker + options.tracker_ppm * 1e-6 * dist


class TrackerIdentification:
    """The identification problem of one model and one tracker campaign.

    Parameters
    ----------
    model : RobotModel
    campaign : Campaign
        Only ``tracker`` and ``tracker_pose`` rows.
    bounds : dict, optional
        ``{name: (lower, upper)}`` deviation overrides [mm or deg].
    compiled : bool
    keep_absorbed : bool
        Keep the parameters of :func:`absorbed_parameters` (for the analysis, which
        measures that the rows do not see them).
    """

    def __init__(self, model, campaign, bounds: dict | None = None, compiled: bool = True,
                 keep_absorbed: bool = False):
        t0 = time.perf_counter()
        if bounds:
            model = model.with_bounds(bounds)
        campaign.validate(model.n_joints)
        if len(campaign.tracker_rows) != campaign.n_rows:
            raise InputError(f"{campaign.source}: not a tracker campaign")
        absorbed = set() if keep_absorbed else set(absorbed_parameters(model))
        self.dropped = [n for n in model.identified if n in absorbed]
        kept = [n for n in model.identified if n not in absorbed]
        if not kept:
            raise InputError(f"{model.source}: the model identifies no parameter a tracker "
                             f"can see (its identified ones, {', '.join(self.dropped)}, are "
                             "absorbed by the stations and targets)")
        self.model = model = model.with_identified(kept)
        self.campaign, self.chain = campaign, Chain(model)
        self.names, self.nid = model.identified, len(model.identified)
        self.x_to_internal, self.x_to_file = decision_units(model)
        self.rows = tracker_rows(self.chain, self.x_to_internal, compiled)
        sd = np.array([model.prior.get(n, np.inf) for n in self.names])
        #: the model's declared prior on the deviations, as pseudo-rows (decision units)
        self.prior_w = self.x_to_file / sd
        self._layout()
        self.build_time = time.perf_counter() - t0

    def _layout(self):
        c = self.campaign
        station, target = c.station_target(np.arange(c.n_rows))
        self.stations, self.targets = c.stations, c.targets
        self.target_kind = {t: str(c.kind[np.flatnonzero(target == t)[0]]) for t in self.targets}
        col = self.nid
        self.target_cols = {}
        for t in self.targets:
            self.target_cols[t] = col
            col += TARGET_DIM[self.target_kind[t]]
        self.station_cols = {}
        for s in self.stations:
            self.station_cols[s] = col
            col += STATION_DIM
        self.nx = col
        self.groups, r0 = [], 0  # (kind, rows, station, target, first residual)
        for s in self.stations:
            for t in self.targets:
                rows = np.flatnonzero((station == s) & (target == t))
                if len(rows):
                    kind = self.target_kind[t]
                    self.groups.append((kind, rows, s, t, r0))
                    r0 += RESIDUAL_DIM[kind] * len(rows)
        self.n_residuals = r0

    # -- numbers -----------------------------------------------------------------------------
    def start(self, p_file=None) -> dict:
        """The closed-form start of the stations and targets (nominal kinematics)."""
        stations, targets = initial_tracker_frames(self.chain, self.campaign, p_file)
        return {"stations": stations, "targets": targets}

    def pack(self, start: dict, options: SolveOptions, xyz=None, keep=None) -> list:
        """The numeric inputs of every group's mapped call (`keep`: rows kept, default all;
        a rejected row weighs 0)."""
        c = self.campaign
        xyz = c.xyz if xyz is None else xyz
        keep = np.ones(c.n_rows, bool) if keep is None else keep
        out = []
        for kind, rows, s, t, _ in self.groups:
            R0, t0 = start["stations"][s]
            S0 = np.concatenate([R0.ravel(order="F"), t0])
            w = keep[rows] / row_sigmas(xyz[rows], options)
            Y = xyz[rows].T
            extra = []
            if kind == "tracker_pose":
                Rm = rotation_from_quaternion(c.quat[rows])  # (m, 3, 3)
                Y = np.vstack([Y, Rm.transpose(0, 2, 1).reshape(len(rows), 9).T])
                extra = [start["targets"][t][1].ravel(order="F")]
                w = np.vstack([w, keep[rows] / np.radians(options.sigma_tracker_angle)])
            out.append((np.radians(c.q[rows]).T, Y, S0, extra, np.atleast_2d(w)))
        return out

    def residuals(self, x, data):
        """Weighted residuals, shape (n_residuals,), and their Jacobian (n_residuals, nx)."""
        r = np.zeros(self.n_residuals)
        J = np.zeros((self.n_residuals, self.nx))
        d = x[:self.nid]
        for (kind, rows, s, t, r0), (Q, Y, S0, extra, W) in zip(self.groups, data):
            m, k = len(rows), RESIDUAL_DIM[kind]
            jt, js, nt = self.target_cols[t], self.station_cols[s], TARGET_DIM[kind]
            o, st = x[jt:jt + nt], x[js:js + STATION_DIM]
            rk, Jk = self.rows.mapped(kind, m)(Q, Y, d, o, st, S0, *extra, W)
            r[r0:r0 + k * m] = rk.full().T.ravel()
            Jk = Jk.full().reshape(k, m, -1).transpose(1, 0, 2).reshape(k * m, -1)
            J[r0:r0 + k * m, :self.nid] = Jk[:, :self.nid]
            J[r0:r0 + k * m, jt:jt + nt] = Jk[:, self.nid:self.nid + nt]
            J[r0:r0 + k * m, js:js + STATION_DIM] = Jk[:, self.nid + nt:]
        return r, J

    def _with_prior(self, x, data):
        """The residuals and Jacobian with the model's prior rows appended (a MAP fit; the
        reported std are the data's alone, as for the other kinds)."""
        r, J = self.residuals(x, data)
        if not np.any(self.prior_w):
            return r, J
        P = np.zeros((self.nid, self.nx))
        P[np.arange(self.nid), np.arange(self.nid)] = self.prior_w
        return np.concatenate([r, self.prior_w * x[:self.nid]]), np.vstack([J, P])

    def bounds(self, bounded: bool):
        lb, ub = np.full(self.nx, -np.inf), np.full(self.nx, np.inf)
        if bounded:
            lo, hi = self.model.bounds()
            lb[:self.nid], ub[:self.nid] = lo / self.x_to_file, hi / self.x_to_file
        return lb, ub

    def solve(self, options: SolveOptions | None = None, xyz=None):
        """Identify the parameters, the stations and the targets; see :class:`Result`."""
        options = options or SolveOptions()
        options.check()
        t0 = time.perf_counter()
        xyz = self.campaign.xyz if xyz is None else np.asarray(xyz, float)
        start = self.start() if xyz is self.campaign.xyz else \
            TrackerIdentification.start(self._with_xyz(xyz))
        x = np.zeros(self.nx)
        for t in self.targets:
            x[self.target_cols[t]:self.target_cols[t] + 3] = start["targets"][t][0]
        lb, ub = self.bounds(options.bounded)
        keep = np.ones(self.campaign.n_rows, bool)
        iterations, rounds = 0, 0
        for rounds in range(1, options.max_rounds + 1):
            data = self.pack(start, options, xyz, keep)
            x, success, status, it = levenberg_marquardt(lambda x: self._with_prior(x, data), x,
                                                         lb, ub)
            iterations += it
            if not success or not options.reject_outliers:
                break
            new = self._inliers(x, start, options, xyz, keep)
            if np.array_equal(new, keep) or rounds == options.max_rounds:
                break
            keep = new
        r, J = self.residuals(x, data)
        run = {"success": success, "status": status, "iterations": iterations, "rounds": rounds,
               "solve_time_s": time.perf_counter() - t0, "keep": keep,
               "build_time_s": self.build_time, "compiled": self.rows.compiled}
        return tracker_result(self, x, r, J, start, options, run)

    def _inliers(self, x, start, options, xyz, keep) -> np.ndarray:
        """The rows to keep at `x`: every row (a rejected one may come back once the fit no
        longer leans on an outlier) but those whose chi-square (3 or 6 dof) is improbable at
        ``outlier_alpha``, against a robust scale of the kept rows (never below the stated
        sigmas); a station or a target keeps at least 3 rows."""
        from scipy.special import chdtri

        r, _ = self.residuals(x, self.pack(start, options, xyz))
        stat, dof = np.zeros(self.campaign.n_rows), np.zeros(self.campaign.n_rows)
        for kind, rows, *_, r0 in self.groups:
            k = RESIDUAL_DIM[kind]
            stat[rows] = np.sum(r[r0:r0 + k * len(rows)].reshape(len(rows), k) ** 2, axis=1)
            dof[rows] = k
        scale = max(1.0, float(np.median(stat[keep] / chdtri(dof[keep], 0.5))))
        bad = np.flatnonzero(stat / scale > chdtri(np.maximum(dof, 1), options.outlier_alpha))
        station, target = self.campaign.station_target(np.arange(self.campaign.n_rows))
        out = np.ones(self.campaign.n_rows, bool)
        for i in bad[np.argsort(-stat[bad])]:
            out[i] = False
            if min(out[station == station[i]].sum(), out[target == target[i]].sum()) < 3:
                out[i] = True
        return out

    def _with_xyz(self, xyz):
        view = object.__new__(TrackerIdentification)
        view.__dict__.update(self.__dict__)
        view.campaign = self.campaign.with_xyz(xyz)
        return view


def levenberg_marquardt(fun, x0, lb, ub, max_iter: int = 100, rtol: float = 1e-12):
    """Minimise ``|r(x)|^2`` inside the box ``[lb, ub]`` (steps projected onto it).

    `fun` returns ``(r, J)``. Marquardt's damping ``lam diag(J^T J)``; converged when the
    Gauss-Newton model of the next step, or the step taken, lowers the cost by less than
    `rtol` of it.

    Returns
    -------
    x : ndarray
    success : bool
    status : str
    iterations : int
    """
    x = np.clip(np.asarray(x0, float), lb, ub)
    r, J = fun(x)
    cost, lam = float(r @ r), 1e-4
    for it in range(1, max_iter + 1):
        g, H = J.T @ r, J.T @ J
        D = np.maximum(np.diag(H), 1e-12 * max(np.diag(H).max(), 1e-300))
        while True:
            try:
                step = -np.linalg.solve(H + lam * np.diag(D), g)
            except np.linalg.LinAlgError:
                step = -np.linalg.lstsq(H + lam * np.diag(D), g, rcond=None)[0]
            step = np.clip(x + step, lb, ub) - x
            # the Gauss-Newton model's decrease of |r|^2: nothing left to gain ends it
            predicted = -2.0 * (g @ step) - step @ H @ step
            if predicted <= rtol * max(cost, 1e-300):
                return x, True, "Solve_Succeeded", it
            rn, Jn = fun(x + step)
            cn = float(rn @ rn)
            if cn < cost:
                break
            lam *= 10.0
            if lam > 1e16:  # no step lowers the cost: a stationary point
                return x, True, "Solve_Succeeded", it
        small = cost - cn <= rtol * cost
        x, r, J, cost = x + step, rn, Jn, cn
        lam = max(lam / 10.0, 1e-12)
        if small:
            return x, True, "Solve_Succeeded", it
    return x, False, "Maximum_Iterations_Exceeded", max_iter
