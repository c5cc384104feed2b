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

__all__ = ["NumericalIK"]


class NumericalIK:
    """Numerical IK of one model.

    Parameters
    ----------
    chain : Chain
    rotation_weight : float, [mm/rad]
        Weight of the orientation error against the position error (pose form).
    """

    def __init__(self, chain: Chain, rotation_weight: float = 100.0):
        self.chain = chain
        q, p = chain.q_sym, chain.p_sym
        T = chain.tool_sx
        Tt = ca.SX.sym("T_target", 4, 4)
        pos = T[:3, 3] - Tt[:3, 3]
        E = ca.mtimes(Tt[:3, :3].T, T[:3, :3])
        rot = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
        self._fun = {
            "position": ca.Function("numik_position", [q, p, Tt], [pos, ca.jacobian(pos, q)]),
            "pose": ca.Function("numik_pose", [q, p, Tt],
                                [ca.vertcat(pos, rotation_weight * rot),
                                 ca.jacobian(ca.vertcat(pos, rotation_weight * rot), q)]),
        }
        self._lim = np.radians(chain.model.limits)
        self._maps: dict = {}

    def _eval(self, form, q, p, T):
        from .compiled import mapped_pose_residuals

        return mapped_pose_residuals(self._fun[form], self._maps.setdefault(form, {}), q, p, T,
                                     3 if form == "position" else 6)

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
            JJt = J @ np.swapaxes(J, 1, 2)
            k = JJt.shape[1]
            damp = (lam[active] * np.trace(JJt, axis1=1, axis2=2) / k)[:, None, None] * np.eye(k)
            step = -(np.swapaxes(J, 1, 2) @ np.linalg.solve(JJt + damp, e[..., None]))[..., 0]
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
