"""Plain-numpy MDH forward kinematics, independent of CasADi.

This is deliberately a second implementation: the tests check the symbolic
chain against it, and the speed benchmark uses it for the paper's baseline
(finite differences + Levenberg-Marquardt). Nothing in the solve path uses it.
All inputs are in mm and **radians**.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rot_x", "rot_y", "rot_z", "trans", "link_transforms", "fk_numpy"]


def _stack(rows, shape):
    return np.moveaxis(np.array(rows, dtype=float), (0, 1), (-2, -1)).reshape(shape + (4, 4))


def rot_z(t):
    t = np.asarray(t, dtype=float)
    c, s, z, o = np.cos(t), np.sin(t), np.zeros_like(t), np.ones_like(t)
    return _stack([[c, -s, z, z], [s, c, z, z], [z, z, o, z], [z, z, z, o]], t.shape)


def rot_x(t):
    t = np.asarray(t, dtype=float)
    c, s, z, o = np.cos(t), np.sin(t), np.zeros_like(t), np.ones_like(t)
    return _stack([[o, z, z, z], [z, c, -s, z], [z, s, c, z], [z, z, z, o]], t.shape)


def rot_y(t):
    t = np.asarray(t, dtype=float)
    c, s, z, o = np.cos(t), np.sin(t), np.zeros_like(t), np.ones_like(t)
    return _stack([[c, z, s, z], [z, o, z, z], [-s, z, c, z], [z, z, z, o]], t.shape)


def trans(x, y, z):
    x = np.asarray(x, dtype=float)
    T = np.broadcast_to(np.eye(4), x.shape + (4, 4)).copy()
    T[..., 0, 3], T[..., 1, 3], T[..., 2, 3] = x, y, z
    return T


def link_transforms(q, theta, d, a, alpha, beta):
    """Rz(theta+q) Tz(d) Tx(a) Rx(alpha) Ry(beta) as the product of five matrices."""
    q = np.asarray(q, dtype=float)
    zero = np.zeros_like(q)
    return (rot_z(theta + q) @ trans(zero, zero, zero + d) @ trans(zero + a, zero, zero)
            @ rot_x(zero + alpha) @ rot_y(zero + beta))


def fk_numpy(q, p, tool: bool = True, prismatic=None):
    """Forward kinematics for many poses.

    Parameters
    ----------
    q : ndarray, shape (n_poses, n_joints), [rad]
    p : ndarray, shape (5 (n_joints + 1),), [mm, rad]
    tool : bool
        Include the tool frame (the last five parameters).
    prismatic : sequence of bool, optional
        Prismatic joints: ``Rz(theta) Tz(d + q) ...`` with `q` in mm.

    Returns
    -------
    T : ndarray, shape (n_poses, 4, 4)
    """
    q = np.atleast_2d(q)
    n = q.shape[1]
    T = np.broadcast_to(np.eye(4), (q.shape[0], 4, 4)).copy()
    for i in range(n):
        if prismatic is not None and prismatic[i]:
            th, d, a, al, be = p[5 * i:5 * i + 5]
            T = T @ link_transforms(np.zeros(q.shape[0]), th, d + q[:, i], a, al, be)
            continue
        T = T @ link_transforms(q[:, i], *p[5 * i:5 * i + 5])
    if tool:
        T = T @ link_transforms(np.zeros(q.shape[0]), *p[5 * n:5 * n + 5])
    return T
