"""Rotations and frames: URDF roll-pitch-yaw, and camera frames that look at a point."""

from __future__ import annotations

import numpy as np

__all__ = ["rotation_from_rpy", "rpy_from_rotation", "camera_frames_looking_at"]


def rotation_from_rpy(rpy_rad) -> np.ndarray:
    """URDF roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = rpy_rad
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rpy_from_rotation(R) -> np.ndarray:
    """Inverse of :func:`rotation_from_rpy` [rad]; at pitch +-90 deg roll is set to 0."""
    R = np.asarray(R, float)
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-12:
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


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
