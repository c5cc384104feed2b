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


def _angle(R) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


def _symmetric(P) -> bool:
    """The corners are a centrally symmetric grid listed in order (a whole chessboard):
    reversing the list is the board turned by 180 deg about its centre."""
    s = P + P[::-1]
    return len(P) > 1 and bool(np.allclose(s, s[0], atol=1e-6))


def consistent_order(views, F, camera):
    """The views with their corners in one order.

    A chessboard's corners are found from either end when the board appears
    turned by more than 90 deg in the image (its pattern is symmetric under a
    half turn), and a view whose order is reversed puts the board half a turn
    away from the others: no mount fits them all. The rotation angle of a
    motion is the same seen from the flange and from the camera (``A X = X B``
    conjugates it), so each view takes the order (as found, or reversed) whose
    camera motions to the other views turn by the flange's angles (the median
    over the others: a motion near 90 deg, which a half turn leaves near 90,
    does not decide it), until no view changes. Views whose corners are not a
    whole symmetric grid (ChArUco ids are unique) keep theirs.

    Returns
    -------
    views : list of BoardView
    flipped : list of str
        The names of the views whose order was reversed.
    """
    from .handeye import BoardView

    n = len(views)
    sym = [_symmetric(v.object_points) for v in views]
    alt = [BoardView(v.name, v.q, v.object_points[::-1].copy(), v.image_points) if s else v
           for v, s in zip(views, sym)]
    R = [[T[:3, :3] for T in _board_poses(vs, camera)] for vs in (views, alt)]
    a = np.array([[_angle(F[i][:3, :3].T @ F[j][:3, :3]) for j in range(n)] for i in range(n)])
    order = [0] * n
    for _ in range(n):
        changed = False
        for j in np.flatnonzero(sym):
            cost = [np.median([abs(a[i, j] - _angle(R[order[i]][i] @ R[o][j].T))
                               for i in range(n) if i != j]) for o in (0, 1)]
            o = int(np.argmin(cost))
            changed |= o != order[j]
            order[j] = o
        if not changed:
            break
    return ([alt[j] if order[j] else views[j] for j in range(n)],
            [views[j].name for j in range(n) if order[j]])
