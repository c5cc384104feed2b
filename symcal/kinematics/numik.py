"""Numerical inverse kinematics for any revolute chain (redundant arms included).

Damped least squares (Levenberg-Marquardt) on the CasADi chain, vectorised
over many targets and seeds at once, inside the joint limits. The position
form reaches a tool point (a ball); the pose form a whole tool frame. Among
the converged seeds of a target, the solution nearest a reference
configuration is returned.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .chain import Chain

__all__ = ["NumericalIK", "SelfMotionIK", "ik_for"]


class NumericalIK:
    """Numerical IK of one model.

    Parameters
    ----------
    chain : Chain
    rotation_weight : float, [mm/rad]
        Weight of the orientation error against the position error (pose form).
    compiled : bool
        Run the residuals and Jacobians as compiled C (cached per model, see
        :mod:`symcal.kinematics.compiled`): worth it for thousands of targets.
    """

    def __init__(self, chain: Chain, rotation_weight: float = 100.0, compiled: bool = False):
        self.chain = chain
        q, p = chain.q_sym, chain.p_sym
        T = chain.tool_sx
        Tt = ca.SX.sym("T_target", 4, 4)
        pos = T[:3, 3] - Tt[:3, 3]
        # the orientation error as R - R_target (9 entries, / sqrt 2: the angle for small
        # errors): zero only at the target, where the skew part of R_target^T R also vanishes
        # at a half-turn, which let the pose form converge to a frame turned by 180 deg
        rot = ca.vec(T[:3, :3] - Tt[:3, :3]) / np.sqrt(2.0)
        e = ca.vertcat(pos, rotation_weight * rot)
        self._fun = {
            "position": ca.Function("numik_position", [q, p, Tt], [pos, ca.jacobian(pos, q)]),
            "pose": ca.Function("numik_pose", [q, p, Tt], [e, ca.jacobian(e, q)]),
        }
        if compiled:
            import hashlib

            from .compiled import compiled_functions
            digest = hashlib.sha256(chain.model.kinematic_key
                                    + np.float64(rotation_weight).tobytes()).hexdigest()[:12]
            funs = compiled_functions(list(self._fun.values()),
                                      f"numik_{chain.n_joints}j_{digest}")
            self._fun = dict(zip(self._fun, funs))
        self._lim = np.radians(chain.model.limits)
        self._maps: dict = {}

    def _eval(self, form, q, p, T):
        from .compiled import mapped_pose_residuals

        return mapped_pose_residuals(self._fun[form], self._maps.setdefault(form, {}), q, p, T,
                                     3 if form == "position" else 12)

    def refine(self, q0_deg, T_target, p_file=None, form: str = "position", tol: float = 1e-9,
               max_iter: int = 100):
        """Damped least squares from `q0_deg`, kept inside the joint limits.

        Parameters
        ----------
        q0_deg : ndarray, shape (m, n), [deg]
        T_target : ndarray, shape (m, 4, 4), [mm]
            For the position form only the translation is used.

        Returns
        -------
        q : ndarray, shape (m, n), [deg]
        ok : ndarray of bool, shape (m,)
            Converged to `tol` [mm] (and [mm-weighted rad] for the pose form).
        """
        q = np.radians(np.array(q0_deg, dtype=float))
        T_target = np.asarray(T_target, float).reshape(-1, 4, 4)
        p = self.chain.p_nominal if p_file is None else self.chain.internal(p_file)
        lam = np.full(len(q), 1e-2)
        ok = np.zeros(len(q), bool)
        active = np.arange(len(q))
        for _ in range(max_iter):
            if not len(active):
                break
            e, J = self._eval(form, q[active], p, T_target[active])
            err = np.max(np.abs(e), axis=1)
            done = err < tol
            ok[active[done]] = True
            active, e, J, err = active[~done], e[~done], J[~done], err[~done]
            if not len(active):
                break
            Jt = np.swapaxes(J, 1, 2)
            if J.shape[1] <= J.shape[2]:  # fewer residuals than joints: J^T (J J^T + D)^-1 e
                JJt = J @ Jt
                k = JJt.shape[1]
                damp = (lam[active] * np.trace(JJt, axis1=1, axis2=2) / k)[:, None, None] * np.eye(k)
                step = -(Jt @ np.linalg.solve(JJt + damp, e[..., None]))[..., 0]
            else:  # (the pose form's 12 residuals): (J^T J + D)^-1 J^T e
                JtJ = Jt @ J
                k = JtJ.shape[1]
                damp = (lam[active] * np.trace(JtJ, axis1=1, axis2=2) / k)[:, None, None] * np.eye(k)
                step = -np.linalg.solve(JtJ + damp, (Jt @ e[..., None]))[..., 0]
            scale = np.minimum(1.0, 0.3 / np.maximum(np.max(np.abs(step), axis=1), 1e-300))
            trial = np.clip(q[active] + step * scale[:, None], self._lim[:, 0], self._lim[:, 1])
            e2, _ = self._eval(form, trial, p, T_target[active])
            better = np.max(np.abs(e2), axis=1) < err
            q[active[better]] = trial[better]
            lam[active] = np.where(better, np.maximum(lam[active] / 3, 1e-9),
                                   np.minimum(lam[active] * 4, 1e6))
        return np.degrees(q), ok

    def solve(self, T_target, p_file=None, form: str = "position", seeds: int = 8,
              q_ref_deg=None, rng=None):
        """Several seeds per target; the converged solution nearest `q_ref_deg` (or the middle
        of the joint ranges).

        Returns
        -------
        q : ndarray, shape (m, n), [deg]
            NaN where no seed converged.
        ok : ndarray of bool, shape (m,)
        """
        rng = rng or np.random.default_rng(0)
        T_target = np.asarray(T_target, float).reshape(-1, 4, 4)
        m, lim = len(T_target), self.chain.model.limits
        ref = lim.mean(axis=1) if q_ref_deg is None else np.asarray(q_ref_deg, float)
        q0 = np.concatenate([np.broadcast_to(ref, (m, len(ref)))] +
                            [rng.uniform(lim[:, 0], lim[:, 1], (m, len(ref)))
                             for _ in range(seeds - 1)])
        q, ok = self.refine(q0, np.tile(T_target, (seeds, 1, 1)), p_file, form)
        q, ok = q.reshape(seeds, m, -1), ok.reshape(seeds, m)
        dist = np.where(ok, np.linalg.norm(q - ref, axis=2), np.inf)
        best = np.argmin(dist, axis=0)
        found = np.isfinite(dist[best, np.arange(m)])
        out = np.where(found[:, None], q[best, np.arange(m)], np.nan)
        return out, found


class SelfMotionIK:
    """Several distinct solutions per target frame, for any revolute chain: the numerical
    counterpart of the closed-form IK's eight branches.

    Each target is solved in the pose form from `starts` deterministic random
    configurations inside the joint limits. For a redundant arm the self-motion is
    sampled too: from each solution, a step of ``null_step`` [deg] both ways along the
    null space of the pose Jacobian, projected back onto the target. Solutions closer
    than ``distinct`` [deg] (joint-space norm) are one; those within ``margin`` [deg]
    of a joint limit are dropped. :meth:`solve` returns an :class:`~.ik.IKResult`
    whose "branches" are these solution slots (labels ``s1`` ...), sorted by the
    distance from the reference configuration.

    Parameters
    ----------
    chain : Chain
    slots : int
        Solutions kept per target (the IKResult's branch count).
    starts : int
        Starts per target: the reference configuration, then random ones.
    margin : float, [deg]
    max_iter : int
        Damped least-squares iterations per start: a start that has not converged
        by then is dropped (there are others; converged ones take about ten).
    """

    def __init__(self, chain: Chain, slots: int = 8, starts: int = 4, margin: float = 5.0,
                 null_step: float = 25.0, distinct: float = 5.0, seed: int = 0,
                 max_iter: int = 25):
        self.chain = chain
        self.nik = NumericalIK(chain, compiled=True)
        self.slots, self.starts, self.margin = slots, starts, margin
        self.null_step, self.distinct, self.seed = null_step, distinct, seed
        self.max_iter = max_iter
        self.labels = tuple(f"s{k + 1}" for k in range(slots))
        lim = chain.model.limits
        if np.any(lim[:, 1] - lim[:, 0] <= 2 * margin):
            raise ValueError(f"a joint range is narrower than twice the margin {margin} deg")

    def _null_steps(self, q, T, p_file):
        """``q +- null_step * n`` with n the self-motion direction, projected back."""
        p = self.chain.p_nominal if p_file is None else self.chain.internal(p_file)
        _, J = self.nik._eval("pose", np.radians(q), p, T)
        _, _, Vt = np.linalg.svd(J)
        n = Vt[:, -1, :]  # the null direction of the 6 x n Jacobian (n > 6)
        n = n / np.maximum(np.max(np.abs(n), axis=1, keepdims=True), 1e-12)
        out = np.concatenate([q + self.null_step * n, q - self.null_step * n])
        return self.nik.refine(out, np.concatenate([T, T]), p_file, "pose",
                               max_iter=self.max_iter)

    def solve(self, T_target, p_file=None, frame: str = "tool", q_ref_deg=None):
        from .ik import IKResult, pose_error

        if frame != "tool":
            raise ValueError("the numerical IK solves for the tool frame")
        T = np.asarray(T_target, float).reshape(-1, 4, 4)
        N, n = len(T), self.chain.n_joints
        lim = self.chain.model.limits
        ref = lim.mean(axis=1) if q_ref_deg is None or len(q_ref_deg) != n else \
            np.asarray(q_ref_deg, float)
        rng = np.random.default_rng(self.seed)
        lo, hi = lim[:, 0] + self.margin, lim[:, 1] - self.margin
        q0 = np.concatenate([np.broadcast_to(ref, (N, n))]
                            + [rng.uniform(lo, hi, (N, n)) for _ in range(self.starts - 1)])
        TT = np.tile(T, (self.starts, 1, 1))
        q, ok = self.nik.refine(q0, TT, p_file, "pose", max_iter=self.max_iter)
        qs, oks, owner = [q], [ok], [np.tile(np.arange(N), self.starts)]
        if n > 6 and self.null_step > 0 and np.any(ok):
            q2, ok2 = self._null_steps(q[ok], TT[ok], p_file)
            own = np.tile(np.arange(N), self.starts)[ok]
            qs.append(q2), oks.append(ok2), owner.append(np.concatenate([own, own]))
        q, ok, owner = np.concatenate(qs), np.concatenate(oks), np.concatenate(owner)
        ok &= np.all((q >= lo - 1e-9) & (q <= hi + 1e-9), axis=1)
        out = np.full((N, self.slots, n), np.nan)
        good = np.zeros((N, self.slots), bool)
        for i in range(N):
            cand = q[(owner == i) & ok]
            if not len(cand):
                continue
            cand = cand[np.argsort(np.linalg.norm(cand - ref, axis=1))]
            kept = []
            for c in cand:
                if all(np.linalg.norm(c - k) >= self.distinct for k in kept):
                    kept.append(c)
                if len(kept) == self.slots:
                    break
            out[i, :len(kept)] = kept
            good[i, :len(kept)] = True
        status = np.where(good, 0, 3)
        T_reached = np.full((N, self.slots, 4, 4), np.nan)
        if np.any(good):
            T_reached[good] = self.chain.tool_pose(out[good], p_file)
        dp, dr = pose_error(T_reached, T[:, None])
        return IKResult(q=out, ok=good, status=status, position_error=dp, rotation_error=dr,
                        labels=self.labels)


def ik_for(chain: Chain, **numerical):
    """The closed-form IK where the model has its geometry (a 6R spherical wrist), else
    :class:`SelfMotionIK` (with the keyword arguments given)."""
    from .ik import IK, closed_form_problem

    return SelfMotionIK(chain, **numerical) if closed_form_problem(chain.model) else IK(chain)
