"""Inverse kinematics: every closed-form branch of the nominal arm, refined on actual parameters.

The closed form covers the usual industrial 6R geometry (Staubli TX, PUMA, KUKA, ABB, Fanuc
...): ``alpha1 = +-90``, ``alpha2 = 0`` (joints 2 and 3 parallel), ``alpha3 = +-90``, a
spherical wrist (``a4 = a5 = d5 = a6 = 0``, ``alpha4, alpha5 = +-90``) and ``beta = 0`` in
the nominal model. Any offsets ``a1, d1, d2, d3, a3, d4, d6`` and any tool are allowed.
Whether a model qualifies is read from its nominal values, never from its name.

Every nominal solution is then refined by damped Gauss-Newton on the chain evaluated with the
*actual* parameters: the result reaches the target on the non-nominal robot to about 1e-10 mm.

Branch labels
-------------
Each of the up to eight branches is labelled ``shoulder-elbow-wrist``:

- ``shoulder``: ``front`` when the wrist centre lies on the positive side of
  the shoulder plane (``u >= 0`` in the derivation below), else ``back``;
- ``elbow``: ``up`` or ``down``, the sign of the elbow angle ``phi``;
- ``wrist``: ``noflip`` or ``flip``, the sign of ``sin(theta5 + q5)``.
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .chain import Chain
from ..errors import ModelError

__all__ = ["IK", "IKResult", "BRANCHES", "pose_error", "closed_form_problem"]

BRANCHES = tuple(f"{s}-{e}-{w}" for s, e, w in
                 itertools.product(("front", "back"), ("up", "down"), ("noflip", "flip")))

#: Failure codes of :attr:`IKResult.status`.
STATUS = {0: "ok", 1: "unreachable", 2: "joint limits", 3: "not converged"}


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(np.shape(t) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(np.shape(t) + (3, 3))
    R[..., 0, 0], R[..., 1, 1], R[..., 1, 2], R[..., 2, 1], R[..., 2, 2] = 1.0, c, -s, s, c
    return R


def _wrap(a):
    """Wrap angles [rad] into (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


@dataclass(frozen=True)
class IKResult:
    """All branches for a batch of targets.

    Attributes
    ----------
    q : ndarray, shape (n_targets, 8, n_joints), [deg]
        Refined joint angles, NaN where the branch failed.
    ok : ndarray of bool, shape (n_targets, 8)
    status : ndarray of int, shape (n_targets, 8)
        0 ok, 1 unreachable, 2 outside joint limits, 3 refinement not converged.
    position_error : ndarray, shape (n_targets, 8), [mm]
    rotation_error : ndarray, shape (n_targets, 8), [rad]
    labels : tuple of str
        The eight branch labels, :data:`BRANCHES`.
    """

    q: np.ndarray
    ok: np.ndarray
    status: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray
    labels: tuple = BRANCHES

    def reason(self, target: int, branch: int) -> str:
        return STATUS[int(self.status[target, branch])]


def pose_error(T, T_target):
    """Position [mm] and rotation [rad] distance between frames, shape (...,)."""
    T, T_target = np.asarray(T), np.asarray(T_target)
    dp = np.linalg.norm(T[..., :3, 3] - T_target[..., :3, 3], axis=-1)
    R = np.swapaxes(T_target[..., :3, :3], -1, -2) @ T[..., :3, :3]
    skew = 0.5 * (R - np.swapaxes(R, -1, -2))
    s = np.linalg.norm(np.stack([skew[..., 2, 1], skew[..., 0, 2], skew[..., 1, 0]], -1), axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return dp, np.arctan2(s, c)


def closed_form_problem(model) -> str | None:
    """Why the closed-form IK does not apply to `model` (None: it does, a 6R spherical wrist)."""
    if model.n_joints != 6:
        return f"closed-form IK needs 6 joints, the model has {model.n_joints}"
    if any(model.prismatic):
        return "closed-form IK covers revolute arms; the model has a prismatic joint"
    P = model.nominal  # (7, 5): theta d a alpha beta, mm/deg
    checks = {
        "alpha1 = +-90": abs(abs(P[0, 3]) - 90) < 1e-9, "alpha2 = 0": abs(P[1, 3]) < 1e-9,
        "alpha3 = +-90": abs(abs(P[2, 3]) - 90) < 1e-9,
        "alpha4 = +-90": abs(abs(P[3, 3]) - 90) < 1e-9,
        "alpha5 = +-90": abs(abs(P[4, 3]) - 90) < 1e-9,
        "a4 = a5 = a6 = 0": abs(P[3, 2]) + abs(P[4, 2]) + abs(P[5, 2]) < 1e-12,
        "d5 = 0": abs(P[4, 1]) < 1e-12, "beta1..6 = 0": np.all(np.abs(P[:6, 4]) < 1e-12),
    }
    failed = [k for k, v in checks.items() if not v]
    if failed:
        return "closed-form IK needs a spherical-wrist arm; nominal model violates " + \
            ", ".join(failed)
    return None


class IK:
    """Inverse kinematics of one model.

    Parameters
    ----------
    chain : Chain
    rotation_weight : float, [mm/rad]
        Weight of rotation errors against position errors in the refinement.
    compiled : bool
        Run the refinement's residual and Jacobian as compiled C (cached per
        model, see :mod:`symcal.kinematics.compiled`).

    Raises
    ------
    ModelError
        If the nominal model does not have the geometry of the closed form.
    """

    def __init__(self, chain: Chain, rotation_weight: float = 100.0, compiled: bool = True):
        self.chain = chain
        model = chain.model
        problem = closed_form_problem(model)
        if problem:
            raise ModelError(problem, model.source)
        self.rotation_weight = float(rotation_weight)
        # How far [mm] a target may lie outside the nominal reach and still be
        # handed to the refinement on the actual parameters.
        self.reach_tol_mm = 5.0
        self._nom = chain.internal(model.nominal.reshape(-1)).reshape(7, 5)
        self._limits = np.radians(model.limits)
        q, p = chain.q_sym, chain.p_sym
        Tt = ca.SX.sym("T_target", 4, 4)
        funs = [self._newton_function(T, q, p, Tt, name)
                for name, T in (("tool", chain.tool_sx), ("flange", chain.flange_sx))]
        if compiled:
            from .compiled import compiled_functions
            digest = hashlib.sha256(model.kinematic_key).hexdigest()[:12]
            funs = compiled_functions(funs, f"ik_{model.n_joints}j_{digest}")
        self._newton = dict(zip(("tool", "flange"), funs))
        self._maps: dict = {}

    def _newton_function(self, T, q, p, Tt, name):
        R, Rt = T[:3, :3], Tt[:3, :3]
        E = ca.mtimes(Rt.T, R)
        e_rot = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
        e = ca.vertcat(T[:3, 3] - Tt[:3, 3], self.rotation_weight * e_rot)
        return ca.Function(f"ik_newton_{name}", [q, p, Tt], [e, ca.jacobian(e, q)],
                           ["q", "p", "T_target"], ["e", "J"])

    # -- closed form ---------------------------------------------------------
    def nominal_flange(self, T_flange):
        """Closed-form branches of the nominal arm.

        Parameters
        ----------
        T_flange : ndarray, shape (n_targets, 4, 4), [mm]

        Returns
        -------
        q : ndarray, shape (n_targets, 8, 6), [rad]
            Angles wrapped to (-pi, pi], NaN where the branch does not exist.
        """
        T = np.asarray(T_flange, dtype=float).reshape(-1, 4, 4)
        (th, d, a, al, _) = self._nom.T  # each shape (7,)
        s1, s3, s4, s5 = np.sin(al[0]), np.sin(al[2]), np.sin(al[3]), np.sin(al[4])
        h = d[1] + d[2]
        R06 = T[:, :3, :3]
        z5 = R06 @ _rx(-al[5]) @ np.array([0.0, 0.0, 1.0])
        w = T[:, :3, 3] - d[5] * z5  # wrist centre, (N, 3)
        wx, wy, wz = w.T
        r3 = np.hypot(a[2], s3 * d[3])
        gamma = np.arctan2(-s3 * d[3], a[2])
        out = np.full((T.shape[0], 8, 6), np.nan)
        with np.errstate(invalid="ignore"):
            rho2 = wx ** 2 + wy ** 2 - h ** 2
            # Tolerate targets a hair outside the nominal reach: refinement on the
            # actual parameters decides whether they are reachable.
            tol = self.reach_tol_mm
            u_abs = np.sqrt(np.where(rho2 > -2 * tol * abs(h) - tol ** 2, np.maximum(rho2, 0), np.nan))
            for k, (sh, el, wr) in enumerate(itertools.product((1, -1), (1, -1), (1, -1))):
                u = sh * u_abs
                t1 = np.arctan2(wy, wx) - np.arctan2(-h * s1, u)
                x1 = u - a[0]
                y1 = (wz - d[0]) / s1
                c3 = (x1 ** 2 + y1 ** 2 - a[1] ** 2 - r3 ** 2) / (2 * a[1] * r3)
                c3_tol = tol * (a[1] + r3) / (a[1] * r3)
                c3 = np.where(np.abs(c3) <= 1 + c3_tol, np.clip(c3, -1, 1), np.nan)
                phi = el * np.arccos(c3)
                t3 = phi - gamma
                t2 = np.arctan2(y1, x1) - np.arctan2(r3 * np.sin(phi), a[1] + r3 * np.cos(phi))
                R03 = (_rz(t1) @ _rx(al[0]) @ _rz(t2) @ _rx(al[1]) @ _rz(t3) @ _rx(al[2]))
                M = np.swapaxes(R03, -1, -2) @ R06 @ _rx(-al[5])
                c5 = np.clip(-M[:, 2, 2] / (s4 * s5), -1.0, 1.0)
                t5 = np.arctan2(wr * np.sqrt(1.0 - c5 ** 2), c5)
                sn5 = s5 * np.sin(t5)
                singular = np.abs(sn5) < 1e-12
                t4 = np.where(singular, 0.0, np.arctan2(M[:, 1, 2] / np.where(singular, 1, sn5),
                                                         M[:, 0, 2] / np.where(singular, 1, sn5)))
                A = _rz(t4) @ _rx(al[3]) @ _rz(t5) @ _rx(al[4])
                Nm = np.swapaxes(A, -1, -2) @ M
                t6 = np.arctan2(Nm[:, 1, 0], Nm[:, 0, 0])
                t = np.stack([t1, t2, t3, t4, t5, t6], axis=-1)
                out[:, k, :] = _wrap(t - th[:6])
        return out

    def _fit_limits(self, q, q_ref):
        """Choose q + 2 pi k inside the limits, closest to q_ref; NaN if none."""
        lo, hi = self._limits[:, 0], self._limits[:, 1]
        best = np.full_like(q, np.nan)
        best_dist = np.full_like(q, np.inf)
        for k in (-1, 0, 1):
            cand = q + 2 * np.pi * k
            inside = (cand >= lo - 1e-12) & (cand <= hi + 1e-12)
            dist = np.abs(cand - q_ref)
            better = inside & (dist < best_dist)
            best = np.where(better, cand, best)
            best_dist = np.where(better, dist, best_dist)
        return best

    # -- refinement ----------------------------------------------------------
    def refine(self, q0_deg, T_target, p_file=None, frame: str = "tool",
               tol: float = 1e-10, max_iter: int = 30):
        """Damped Gauss-Newton from `q0_deg` to `T_target` on parameters `p_file`.

        Parameters
        ----------
        q0_deg : ndarray, shape (m, 6), [deg]
        T_target : ndarray, shape (m, 4, 4), [mm]
        p_file : ndarray, shape (35,), [mm, deg], optional
        frame : {"tool", "flange"}

        Returns
        -------
        q : ndarray, shape (m, 6), [deg]
        converged : ndarray of bool, shape (m,)
        """
        q = np.radians(np.asarray(q0_deg, dtype=float)).copy()
        T_target = np.asarray(T_target, dtype=float).reshape(-1, 4, 4)
        m = q.shape[0]
        if m == 0:
            return q, np.zeros(0, bool)
        p = self.chain.p_nominal if p_file is None else self.chain.internal(p_file)
        converged = np.zeros(m, bool)
        finite = np.all(np.isfinite(q), axis=1)
        q[~finite] = 0.0
        active = np.flatnonzero(finite)
        for _ in range(max_iter):
            if not len(active):
                break
            e, J = self._evaluate(frame, q[active], p, T_target[active])
            err = np.max(np.abs(e), axis=1)
            done = err < tol
            converged[active[done]] = True
            active, e, J = active[~done], e[~done], J[~done]
            if not len(active):
                break
            JT = np.swapaxes(J, 1, 2)
            H = JT @ J
            # damping relative to the scale of H: an exactly singular wrist (q5 = 0)
            # stays solvable, and a regular H is not changed to 1e-10
            lam = 1e-10 * np.trace(H, axis1=1, axis2=2) / H.shape[1] + 1e-12
            H = H + lam[:, None, None] * np.eye(J.shape[2])
            dq = np.linalg.solve(H, -(JT @ e[..., None]))[..., 0]
            # Guard against wild first steps near singularities.
            scale = np.minimum(1.0, 0.5 / np.maximum(np.max(np.abs(dq), axis=1), 1e-300))
            q[active] += dq * scale[:, None]
        converged &= finite
        q[~finite] = np.nan
        return np.degrees(q), converged

    def _evaluate(self, frame, q, p, T_target):
        """Residual (m, 6) and Jacobian (m, 6, n) of the refinement at `q` [rad]."""
        from .compiled import mapped_pose_residuals

        return mapped_pose_residuals(self._newton[frame], self._maps.setdefault(frame, {}), q, p,
                                     T_target, 6)

    def solve_chosen(self, T_target, pick, p_file=None, frame: str = "tool", q_ref_deg=None):
        """One branch per target, chosen before refinement: 8 times less work than :meth:`solve`.

        Parameters
        ----------
        T_target : ndarray, shape (n_targets, 4, 4), [mm]
        pick : callable
            ``pick(q_nominal, usable) -> index``: `q_nominal` (n_targets, 8, 6)
            [deg] are the nominal closed-form branches, `usable` (n_targets, 8)
            marks those inside the joint limits; it returns the branch to refine
            for every target, shape (n_targets,), -1 for none.
        p_file, frame, q_ref_deg
            As in :meth:`solve`.

        Returns
        -------
        q : ndarray, shape (n_targets, 6), [deg]
            NaN where the chosen branch failed (or none was chosen).
        ok : ndarray of bool, shape (n_targets,)
        """
        T_target = np.asarray(T_target, dtype=float).reshape(-1, 4, 4)
        N = T_target.shape[0]
        p_full = self.chain.model.nominal_vector() if p_file is None else np.asarray(p_file, float)
        T_flange = (T_target @ np.linalg.inv(self.chain.tool_transform(p_full))
                    if frame == "tool" else T_target)
        T_flange = np.linalg.inv(self.chain.model.base) @ T_flange
        q_ref = np.zeros(6) if q_ref_deg is None else np.radians(q_ref_deg)
        q0 = self.nominal_flange(T_flange)
        usable = np.all(np.isfinite(self._fit_limits(q0, q_ref)), axis=2)
        idx = np.asarray(pick(np.degrees(q0), usable), dtype=int)
        todo = idx >= 0
        q = np.full((N, 6), np.nan)
        ok = np.zeros(N, bool)
        if np.any(todo):
            start = np.degrees(q0[np.flatnonzero(todo), idx[todo]])
            qr, conv = self.refine(start, T_target[todo], p_full, frame)
            q_rad = self._fit_limits(np.radians(_wrap_deg(qr)), q_ref)
            good = conv & np.all(np.isfinite(q_rad), axis=1)
            rows = np.flatnonzero(todo)[good]
            q[rows] = np.degrees(q_rad[good])
            ok[rows] = True
        return q, ok

    def solve(self, T_target, p_file=None, frame: str = "tool", q_ref_deg=None) -> IKResult:
        """Every branch for each target, refined on the actual parameters.

        Parameters
        ----------
        T_target : ndarray, shape (n_targets, 4, 4) or (4, 4), [mm]
            Target frames of `frame`.
        p_file : ndarray, shape (35,), [mm, deg], optional
            Actual parameters (nominal by default).
        frame : {"tool", "flange"}
        q_ref_deg : ndarray, shape (6,), [deg], optional
            For joints whose range exceeds 360 deg, the representative closest
            to this reference is chosen (zeros by default).

        Returns
        -------
        IKResult
            Never raises for unreachable targets: they are marked in ``ok``.
        """
        if frame not in self._newton:
            raise ValueError(f"frame must be 'tool' or 'flange', got {frame!r}")
        T_target = np.asarray(T_target, dtype=float).reshape(-1, 4, 4)
        N = T_target.shape[0]
        p_full = self.chain.model.nominal_vector() if p_file is None else np.asarray(p_file, float)
        if frame == "tool":
            T_flange = T_target @ np.linalg.inv(self.chain.tool_transform(p_full))
        else:
            T_flange = T_target
        T_flange = np.linalg.inv(self.chain.model.base) @ T_flange
        q_ref = np.zeros(6) if q_ref_deg is None else np.radians(q_ref_deg)
        q0 = self.nominal_flange(T_flange)  # (N, 8, 6)
        status = np.where(np.any(np.isnan(q0), axis=2), 1, 0)
        flat0 = np.degrees(q0.reshape(-1, 6))
        targets = np.repeat(T_target, 8, axis=0)
        todo = status.reshape(-1) == 0
        q = np.full_like(flat0, np.nan)
        conv = np.zeros(len(flat0), bool)
        if np.any(todo):
            q[todo], conv[todo] = self.refine(flat0[todo], targets[todo], p_full, frame)
        status = status.reshape(-1)
        status[todo & ~conv] = 3
        q_rad = self._fit_limits(np.radians(_wrap_deg(q)), q_ref)
        out_of_range = (status == 0) & np.any(np.isnan(q_rad), axis=1)
        status[out_of_range] = 2
        ok = status == 0
        q_final = np.where(ok[:, None], np.degrees(q_rad), np.nan)
        T_reached = np.full((len(q_final), 4, 4), np.nan)
        if np.any(ok):
            fk = self.chain.tool_pose if frame == "tool" else self.chain.flange_pose
            T_reached[ok] = fk(q_final[ok], p_full)
        dp, dr = pose_error(T_reached, targets)
        return IKResult(q=q_final.reshape(N, 8, 6), ok=ok.reshape(N, 8),
                        status=status.reshape(N, 8), position_error=dp.reshape(N, 8),
                        rotation_error=dr.reshape(N, 8))


def _wrap_deg(q):
    return 180.0 - np.mod(180.0 - q, 360.0)
