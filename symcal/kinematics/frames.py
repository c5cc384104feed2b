"""Rotations and frames: URDF roll-pitch-yaw, and camera frames that look at a point."""

from __future__ import annotations

import numpy as np

__all__ = ["rotation_from_rpy", "rpy_from_rotation", "camera_frames_looking_at", "tool_from_frame",
           "mount_in_model"]


def rotation_from_rpy(rpy_rad) -> np.ndarray:
    """URDF roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = rpy_rad
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rpy_from_rotation(R) -> np.ndarray:
    """Inverse of :func:`rotation_from_rpy` [rad], exact to round-off at every pitch.

    The yaw is taken from the first column (0 when it is vertical, pitch
    +-90 deg), the yaw taken out, and the roll and pitch read from what is then
    exactly ``Ry(pitch) Rx(roll)``: near pitch +-90 deg the yaw alone is ill
    conditioned, and reading the roll from the same tiny entries would lose
    half the digits (1e-8 rad: 1e-5 mm on a metre).
    """
    R = np.asarray(R, float)
    yaw = np.arctan2(R[1, 0], R[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    Rp = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ R  # Rz(-yaw) R
    return np.array([np.arctan2(-Rp[1, 2], Rp[1, 1]), np.arctan2(-Rp[2, 0], Rp[0, 0]), yaw])


def camera_frames_looking_at(points, standoff, tilt_deg, azimuth_deg, roll_deg):
    """Camera frames whose optical axis (z) passes through `points`.

    Parameters
    ----------
    points : ndarray, shape (m, 3), [mm]
    standoff, tilt_deg, azimuth_deg, roll_deg : ndarray, shape (m,)
        Distance along the axis [mm]; angle of the axis from the downward
        vertical, its azimuth and the roll about it [deg].

    Returns
    -------
    T : ndarray, shape (m, 4, 4)
    """
    t, a, r = (np.radians(np.asarray(v, dtype=float)) for v in (tilt_deg, azimuth_deg, roll_deg))
    z = np.stack([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), -np.cos(t)], axis=-1)
    ref = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=-1)
    x0 = ref - np.sum(ref * z, axis=-1, keepdims=True) * z
    x0 /= np.linalg.norm(x0, axis=-1, keepdims=True)
    y0 = np.cross(z, x0)
    x = np.cos(r)[:, None] * x0 + np.sin(r)[:, None] * y0
    y = np.cross(z, x)
    T = np.zeros(z.shape[:-1] + (4, 4))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = x, y, z
    T[:, :3, 3] = np.asarray(points, float) - np.asarray(standoff, float)[:, None] * z
    T[:, 3, 3] = 1.0
    return T


def tool_from_frame(X):
    """The MDH tool row ``theta, d, a, alpha, beta`` [deg, mm] of a camera frame on the flange.

    ``Rz(theta) Tz(d) Tx(a) Rx(alpha) Ry(beta)`` has the frame's axes exactly
    (``R = Rz(theta) Rx(alpha) Ry(beta)``) and its origin on the frame's z
    axis (the optical axis), in the flange's vertical plane at azimuth
    ``theta``: the form of the paper's "joint 7". A point constraint sees only
    the axes and the optical axis, not where the origin lies along it.

    Parameters
    ----------
    X : ndarray, shape (4, 4), [mm]
        The camera frame in the flange frame.

    Returns
    -------
    row : ndarray, shape (5,), [deg, mm, mm, deg, deg]
    along : float, [mm]
        Where the frame's own origin (the optical centre) lies on the optical
        axis from the row's origin (0 when the camera is mounted radially:
        its x axis, or its origin, points from the flange axis). Large values
        say the camera's roll is far from its offset's direction, where the
        row's origin runs off along the axis.
    """
    X = np.asarray(X, float)
    R, c = X[:3, :3], X[:3, 3]
    alpha = np.arcsin(np.clip(R[2, 1], -1, 1))
    beta = np.arctan2(-R[2, 0], R[2, 2])
    theta = np.arctan2(-R[0, 1], R[1, 1])
    u = np.array([np.cos(theta), np.sin(theta), 0.0])
    z = R[:, 2]
    M = np.column_stack([u, [0.0, 0.0, 1.0], -z])
    if abs(np.linalg.det(M)) > 1e-9:
        a, d, s = np.linalg.solve(M, c)
    else:  # the axis lies in the plane: the origin where the axis is nearest the flange
        a, d = float(c @ u), float(c[2])
        s = 0.0
    return np.array([np.degrees(theta), d, a, np.degrees(alpha), np.degrees(beta)]), float(-s)


def mount_in_model(model, X) -> tuple:
    """A camera frame on the flange as the model's own parameters: its ``[tool]`` row and
    the last link's ``a``.

    The paper's tool row alone holds only cameras mounted radially (the optical
    centre in the vertical plane of the flange at the row's azimuth ``theta``).
    Any other mount is held exactly by shifting the flange point along the last
    link's ``x`` (``a_n``: it comes after the last joint's rotation, so it is
    part of the tool), until the optical centre is in that plane; the row then
    puts its origin at the optical centre (``along`` 0). Where that shift is
    ill-conditioned (the row's ``theta`` within about 12 deg of the last
    link's x axis), ``a_n`` stays and the row's origin slides along the optical
    axis instead (``along`` says by how much; see :func:`tool_from_frame`).

    Parameters
    ----------
    model : RobotModel
    X : ndarray, shape (4, 4), [mm]
        The camera frame in the flange frame of `model`'s nominal values.

    Returns
    -------
    values : dict
        ``{"a<n>": ..., "theta<n+1>": ..., "d<n+1>": ..., ...}`` absolute values
        [mm, deg] for the model.
    along : float, [mm]
    """
    X = np.asarray(X, float)
    n = model.n_joints
    al, be = np.radians(model.nominal[n - 1, 3:5])
    R6 = np.array([[1, 0, 0], [0, np.cos(al), -np.sin(al)], [0, np.sin(al), np.cos(al)]]) @ \
        np.array([[np.cos(be), 0, np.sin(be)], [0, 1, 0], [-np.sin(be), 0, np.cos(be)]])
    w = R6.T @ np.array([1.0, 0, 0])
    row, along = tool_from_frame(X)
    th = np.radians(row[0])
    normal = np.array([-np.sin(th), np.cos(th), 0.0])
    shift = 0.0
    if abs(normal @ w) > 0.2:
        shift = float(normal @ X[:3, 3] / (normal @ w))
        X2 = X.copy()
        X2[:3, 3] = X[:3, 3] - shift * w
        row, along = tool_from_frame(X2)
    values = {f"a{n}": float(model.nominal[n - 1, 2] + shift)}
    values.update({f"{k}{n + 1}": float(v) for k, v in zip(("theta", "d", "a", "alpha", "beta"),
                                                            row)})
    return values, along
