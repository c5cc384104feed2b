"""Residual models of external instruments, and their closed-form start.

A laser tracker, an optical CMM or a motion-capture system measures a target
on the flange in its own frame. A ``tracker`` row gives the target's position
``y`` [mm]; a ``tracker_pose`` row also its orientation (a rotation matrix
here, a unit quaternion in the CSV). Per station (one placement of the
instrument) the transform ``instrument <- base`` is unknown; per target its
offset on the flange (a position, and for a pose target an orientation too).

Conventions of the row functions (internal units: mm, rad):

- ``s`` (6,): the station's increment from its start ``S0``: a rotation
  ``Rx(s0) Ry(s1) Rz(s2)`` applied after ``R0`` and a translation added to
  ``t0``; the prediction in the instrument frame is
  ``R0 Rx Ry Rz (T_flange o) + t0 + s[3:]``.
- ``o`` (3,) or (6,): the target's position in the flange frame [mm] and, for
  a pose target, the increment ``Rx Ry Rz`` of its orientation after ``O0``.
- The orientation residual of a pose row is ``vee(E - E^T) / 2`` with
  ``E = R_measured^T R_predicted`` (the sine of the angle times the axis), rad.

:func:`initial_tracker_frames` gives ``S0`` and the targets' start by
alternating an orthogonal Procrustes fit (Kabsch) of every station with a
linear least-squares fit of the offsets, on the nominal kinematics.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .campaign import Campaign

__all__ = ["tracker_residual_function", "tracker_pose_residual_function",
           "initial_tracker_frames", "kabsch", "rotation_from_quaternion",
           "quaternion_from_rotation", "rotation_xyz_sx"]


def rotation_xyz_sx(w):
    """``Rx(w0) Ry(w1) Rz(w2)`` as a 3x3 SX matrix [rad]."""
    c0, s0, c1, s1, c2, s2 = (ca.cos(w[0]), ca.sin(w[0]), ca.cos(w[1]), ca.sin(w[1]),
                              ca.cos(w[2]), ca.sin(w[2]))
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c0, -s0), ca.horzcat(0, s0, c0))
    Ry = ca.vertcat(ca.horzcat(c1, 0, s1), ca.horzcat(0, 1, 0), ca.horzcat(-s1, 0, c1))
    Rz = ca.vertcat(ca.horzcat(c2, -s2, 0), ca.horzcat(s2, c2, 0), ca.horzcat(0, 0, 1))
    return ca.mtimes([Rx, Ry, Rz])


def _predicted(chain, q, p, o, s, S0):
    """Target position and orientation in the instrument frame, and the flange rotation."""
    T = chain.fk_flange(q, p)
    R0 = ca.reshape(S0[:9], 3, 3)
    R = ca.mtimes(R0, rotation_xyz_sx(s[:3]))
    P = ca.mtimes(T[:3, :3], o[:3]) + T[:3, 3]
    return ca.mtimes(R, P) + S0[9:12] + s[3:6], ca.mtimes(R, T[:3, :3])


def tracker_residual_function(chain) -> ca.Function:
    """``tracker(q, y, p, o, s, S0) -> r`` (3,): predicted minus measured position [mm]."""
    q, p = ca.SX.sym("q", chain.n_joints), ca.SX.sym("p", chain.n_params)
    y, o, s, S0 = ca.SX.sym("y", 3), ca.SX.sym("o", 3), ca.SX.sym("s", 6), ca.SX.sym("S0", 12)
    pos, _ = _predicted(chain, q, p, o, s, S0)
    return ca.Function("tracker_residual", [q, y, p, o, s, S0], [pos - y],
                       ["q", "y", "p", "o", "s", "S0"], ["r"])


def tracker_pose_residual_function(chain) -> ca.Function:
    """``tracker_pose(q, y, p, o, s, S0, O0) -> r`` (6,): position [mm], orientation [rad].

    ``y`` (12,) is the measured position then the measured rotation matrix,
    column-major; ``O0`` (9,) the target's start orientation on the flange.
    """
    q, p = ca.SX.sym("q", chain.n_joints), ca.SX.sym("p", chain.n_params)
    y, o, s, S0 = ca.SX.sym("y", 12), ca.SX.sym("o", 6), ca.SX.sym("s", 6), ca.SX.sym("S0", 12)
    O0 = ca.SX.sym("O0", 9)
    pos, R_flange = _predicted(chain, q, p, o, s, S0)
    R_pred = ca.mtimes([R_flange, ca.reshape(O0, 3, 3), rotation_xyz_sx(o[3:6])])
    E = ca.mtimes(ca.reshape(y[3:12], 3, 3).T, R_pred)
    rot = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    return ca.Function("tracker_pose_residual", [q, y, p, o, s, S0, O0],
                       [ca.vertcat(pos - y[:3], rot)], ["q", "y", "p", "o", "s", "S0", "O0"],
                       ["r"])


# -- numbers -----------------------------------------------------------------------------
def rotation_from_quaternion(qwxyz) -> np.ndarray:
    """Rotation matrices of unit quaternions ``(qw, qx, qy, qz)``, shape (..., 3, 3)."""
    q = np.asarray(qwxyz, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def quaternion_from_rotation(R) -> np.ndarray:
    """Unit quaternions ``(qw, qx, qy, qz)`` with ``qw >= 0`` of rotation matrices (..., 3, 3)."""
    R = np.asarray(R, float)
    # The symmetric 4x4 of Bar-Itzhack: its top eigenvector is the quaternion.
    K = np.zeros(R.shape[:-2] + (4, 4))
    K[..., 0, 0] = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    K[..., 0, 1] = K[..., 1, 0] = R[..., 2, 1] - R[..., 1, 2]
    K[..., 0, 2] = K[..., 2, 0] = R[..., 0, 2] - R[..., 2, 0]
    K[..., 0, 3] = K[..., 3, 0] = R[..., 1, 0] - R[..., 0, 1]
    K[..., 1, 1] = R[..., 0, 0] - R[..., 1, 1] - R[..., 2, 2]
    K[..., 2, 2] = R[..., 1, 1] - R[..., 0, 0] - R[..., 2, 2]
    K[..., 3, 3] = R[..., 2, 2] - R[..., 0, 0] - R[..., 1, 1]
    K[..., 1, 2] = K[..., 2, 1] = R[..., 0, 1] + R[..., 1, 0]
    K[..., 1, 3] = K[..., 3, 1] = R[..., 0, 2] + R[..., 2, 0]
    K[..., 2, 3] = K[..., 3, 2] = R[..., 1, 2] + R[..., 2, 1]
    _, V = np.linalg.eigh(K)
    q = V[..., :, -1]
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def kabsch(P, Y):
    """``(R, t)`` minimising ``sum |R P_i + t - Y_i|^2`` (a proper rotation), P, Y (m, 3)."""
    P, Y = np.asarray(P, float), np.asarray(Y, float)
    mp, my = P.mean(axis=0), Y.mean(axis=0)
    U, _, Vt = np.linalg.svd((Y - my).T @ (P - mp))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    R = U @ D @ Vt
    return R, my - R @ mp


def _mean_rotation(Rs) -> np.ndarray:
    """The chordal mean of rotation matrices (m, 3, 3): the nearest rotation to their sum."""
    U, _, Vt = np.linalg.svd(np.sum(Rs, axis=0))
    return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0]) @ Vt


def initial_tracker_frames(chain, campaign: Campaign, p_file=None, iterations: int = 50):
    """Closed-form start of every station and target, on the kinematics `p_file` (nominal).

    Alternates a Kabsch fit of each station (the targets' positions in the
    base frame against the measured ones) with a linear least-squares fit of
    every target offset and station translation given the stations'
    rotations, from offsets at the flange origin.

    Returns
    -------
    stations : dict
        ``{station: (R (3, 3), t (3,) [mm])}``, the instrument <- base transform.
    targets : dict
        ``{target: (o (3,) [mm], O (3, 3) or None)}``: the offset in the flange
        frame and, for a pose target, its orientation on the flange.
    """
    c = campaign
    rows = c.tracker_rows
    st_name, tg_name = c.station_target(rows)
    stations, targets = list(dict.fromkeys(st_name)), list(dict.fromkeys(tg_name))
    si = np.array([stations.index(s) for s in st_name])
    ti = np.array([targets.index(t) for t in tg_name])
    T = chain.flange_pose(c.q[rows], p_file)
    Rf, pf, Y = T[:, :3, :3], T[:, :3, 3], c.xyz[rows]
    o = np.zeros((len(targets), 3))
    Rs, ts = np.repeat(np.eye(3)[None], len(stations), 0), np.zeros((len(stations), 3))
    ns, nt = len(stations), len(targets)
    for _ in range(iterations):
        P = np.einsum("nij,nj->ni", Rf, o[ti]) + pf
        for k in range(ns):
            sel = si == k
            if sel.sum() >= 3:
                Rs[k], ts[k] = kabsch(P[sel], Y[sel])
            else:
                ts[k] = np.mean(Y[sel] - P[sel] @ Rs[k].T, axis=0)
        # y - R_s p_f = R_s R_f o_t + t_s: linear in every o_t and t_s
        A = np.zeros((len(rows), 3, nt + ns, 3))
        RR = np.einsum("nij,njk->nik", Rs[si], Rf)
        A[np.arange(len(rows)), :, ti, :] = RR
        A[np.arange(len(rows)), :, nt + si, :] = np.eye(3)
        A = A.reshape(3 * len(rows), 3 * (nt + ns))
        b = (Y - np.einsum("nij,nj->ni", Rs[si], pf)).ravel()
        sol = np.linalg.lstsq(A, b, rcond=None)[0]
        step = np.abs(sol[:3 * nt] - o.ravel()).max() if nt else 0.0
        o, ts = sol[:3 * nt].reshape(nt, 3), sol[3 * nt:].reshape(ns, 3)
        if step < 1e-9:
            break
    out_t = {}
    for j, t in enumerate(targets):
        sel = np.flatnonzero(ti == j)
        O = None
        if c.kind[rows[sel[0]]] == "tracker_pose":
            Rm = rotation_from_quaternion(c.quat[rows[sel]])
            O = _mean_rotation(np.einsum("nji,njk->nik", RR[sel], Rm))  # (R_s R_f)^T R_meas
        out_t[t] = (o[j].copy(), O)
    return {s: (Rs[k].copy(), ts[k].copy()) for k, s in enumerate(stations)}, out_t
