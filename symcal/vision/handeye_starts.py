"""Starts of the hand-eye refinement: each view's board pose and OpenCV's hand-eye solvers."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .handeye import _T, _inv, _rot

__all__ = []


def _opencv_starts(F, target2cam, methods):
    """``{method: X}`` from OpenCV's solvers (a method that fails is left out)."""
    import cv2

    Rg = [T[:3, :3] for T in F]
    tg = [T[:3, 3].reshape(3, 1) for T in F]
    Rc = [T[:3, :3] for T in target2cam]
    tc = [T[:3, 3].reshape(3, 1) for T in target2cam]
    out = {}
    for m in methods:
        try:
            if m in ("shah", "li"):
                Finv = [_inv(T) for T in F]
                flag = getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{m.upper()}")
                _, _, R, t = cv2.calibrateRobotWorldHandEye(
                    Rc, tc, [T[:3, :3] for T in Finv], [T[:3, 3].reshape(3, 1) for T in Finv],
                    method=flag)
                X = _inv(_T(R, t))  # gripper2cam -> cam2gripper
            else:
                flag = getattr(cv2, f"CALIB_HAND_EYE_{m.upper()}")
                R, t = cv2.calibrateHandEye(Rg, tg, Rc, tc, method=flag)
                X = _T(R, t)
        except cv2.error:
            continue
        if np.all(np.isfinite(X)) and abs(np.linalg.det(X[:3, :3]) - 1) < 1e-6:
            out[m] = X
    return out


def _board_poses(views, camera):
    import cv2

    out = []
    for v in views:
        ok, rv, tv = cv2.solvePnP(v.object_points.astype(np.float64),
                                  v.image_points.astype(np.float64), camera.K, camera.dist,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            raise InputError(f"{v.name}: the board's pose could not be found (solvePnP)")
        out.append(_T(_rot(rv), tv))
    return out
