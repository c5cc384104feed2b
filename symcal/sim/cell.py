"""A simulated camera cell with a known truth: the camera mount, the board and the spheres.

The truth is an arm with deviations, a camera whose mount is off the model's
nominal tool by a given translation and rotation (in random directions), a
calibration board and spheres on stands. Board views and sphere images are
made where a user would take them: the camera is pointed (with the nominal
model's IK, the nominal tool) at where the user believes the target is, and
what the true camera then sees is projected or rendered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..kinematics.chain import Chain
from ..kinematics.frames import camera_frames_looking_at, mount_in_model
from ..kinematics.model import RobotModel

__all__ = ["Cell", "simulated_cell", "look_at_poses", "board_views", "board_images",
           "sphere_in_camera", "sphere_images", "hand_held_pose",
           "gauge_far_ends"]


@dataclass
class Cell:
    """A simulated cell.

    Attributes
    ----------
    model : RobotModel
        The nominal model the user has.
    truth : RobotModel
        The true arm, the true mount in its last link's ``a`` and its ``[tool]``
        (:func:`symcal.kinematics.frames.mount_in_model`).
    along : float, [mm]
        The true optical centre's place on the optical axis from the truth's tool
        origin (:func:`symcal.kinematics.frames.tool_from_frame`).
    camera : Camera
    board : Board or CharucoBoard
    board_pose : ndarray, shape (4, 4), [mm]
        The board frame in the base frame.
    spheres : dict
        ``{name: (3,)}`` true centres in the base frame [mm].
    diameter : float, [mm]
    """

    model: RobotModel
    truth: RobotModel
    along: float
    camera: object
    board: object
    board_pose: np.ndarray
    spheres: dict
    diameter: float = 25.4
    extra: dict = field(default_factory=dict)

    def camera_pose(self, q) -> np.ndarray:
        """True camera frames (optical centre, z the optical axis), shape (m, 4, 4) [mm]."""
        T = Chain(self.truth).tool_pose(np.atleast_2d(q))
        T[:, :3, 3] += self.along * T[:, :3, 2]
        return T

    @property
    def mount(self) -> np.ndarray:
        """The true camera frame in the flange frame of the model's nominal last link,
        shape (4, 4) [mm]: what the hand-eye step finds."""
        return np.array(self.extra["mount"])


def _random_rotation(rng, angle_deg):
    import cv2

    w = rng.normal(size=3)
    return cv2.Rodrigues(w / np.linalg.norm(w) * math.radians(angle_deg))[0]


def simulated_cell(model: RobotModel, camera, board, spheres: dict, deviations=None,
                   mount_mm: float = 5.0, mount_deg: float = 3.0, seed: int = 0,
                   board_centre=(450.0, 0.0, -150.0), diameter: float = 25.4) -> Cell:
    """A cell whose mount is off `model`'s tool by `mount_mm` and `mount_deg`.

    Parameters
    ----------
    deviations : dict, optional
        The true arm's deviations [mm, deg] (the tool's are replaced by the mount).
    board_centre : (3,), [mm]
        Where the board's centre lies in the base frame; the board lies flat
        (its normal up), turned by a random angle about the vertical.
    """
    rng = np.random.default_rng(seed)
    n = model.n_joints
    X0 = Chain(model).tool_transform()
    X = np.eye(4)
    X[:3, :3] = _random_rotation(rng, mount_deg) @ X0[:3, :3]
    u = rng.normal(size=3)
    X[:3, 3] = X0[:3, 3] + mount_mm * u / np.linalg.norm(u)
    values, along = mount_in_model(model, X)
    devs = {k: v for k, v in (deviations or {}).items() if not k.endswith(str(n + 1))}
    truth = model.with_deviations(devs, name=model.name + " (truth)")
    truth = truth.with_deviations({k: v - truth.value(k) for k, v in values.items()})
    yaw = rng.uniform(-math.pi, math.pi)
    Y = np.eye(4)
    Y[:3, :3] = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0],
                          [0, 0, 1.0]])
    x0, y0, x1, y1 = board.extent()
    mid = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    Y[:3, 3] = np.asarray(board_centre, float) - Y[:3, :3] @ mid
    return Cell(model, truth, along, camera, board, Y,
                {k: np.asarray(v, float) for k, v in spheres.items()}, diameter, {"mount": X})


def look_at_poses(model: RobotModel, points, standoff, rng, n: int, max_tilt: float = 35.0,
                  min_tilt: float = 10.0, max_roll: float = 90.0, azimuth=None) -> np.ndarray:
    """Joint angles [deg] (n, n_joints) that point `model`'s tool at `points` (or one point).

    Tilts from the downward vertical in [min_tilt, max_tilt], azimuths and rolls
    drawn uniformly (the azimuth fixed at `azimuth` [deg] if given); targets out of
    reach are drawn again (at most 20 rounds).
    """
    from ..kinematics.numik import ik_for

    ik = ik_for(Chain(model))
    pts = np.broadcast_to(np.asarray(points, float).reshape(-1, 3), (n, 3))
    out = []
    for _ in range(20):
        k = n - len(out)
        if k <= 0:
            break
        tilt = rng.uniform(min_tilt, max_tilt, k)
        az = rng.uniform(0, 360, k) if azimuth is None else np.full(k, float(azimuth))
        roll = rng.uniform(-max_roll, max_roll, k)
        h = np.broadcast_to(np.asarray(standoff, float), (k,)) if np.ndim(standoff) == 0 \
            else rng.uniform(standoff[0], standoff[1], k)
        T = camera_frames_looking_at(pts[len(out):], h, tilt, az, roll)
        res = ik.solve(T, q_ref_deg=(0.0, 30.0, 100.0, 0.0, 50.0, 0.0)[:model.n_joints]
                       if model.n_joints == 6 else None)
        for i in range(k):
            ok = np.nonzero(res.ok[i])[0]
            if len(ok):
                q = res.q[i, ok]
                q5 = np.abs(np.sin(np.radians(q[:, 4]))) if q.shape[1] > 4 else np.ones(len(q))
                good = q[q5 > math.sin(math.radians(10.0))]
                if len(good):
                    out.append(good[0])
    if len(out) < n:
        raise ValueError(f"only {len(out)} of {n} poses reachable")
    return np.array(out[:n])


def board_views(cell: Cell, q, noise_px: float = 0.0, rng=None, min_corners: int = 6):
    """Synthetic corner detections (:class:`symcal.vision.handeye.BoardView`) at poses `q`:
    the board's corners projected by the true camera, plus Gaussian noise [px]; corners
    outside the image are dropped, and views with fewer than `min_corners`."""
    from ..vision.handeye import BoardView, _project

    rng = rng or np.random.default_rng(0)
    P = cell.board.object_points().astype(float)
    Pb = P @ cell.board_pose[:3, :3].T + cell.board_pose[:3, 3]
    out = []
    for k, (qi, T) in enumerate(zip(np.atleast_2d(q), cell.camera_pose(q))):
        Pc = (Pb - T[:3, 3]) @ T[:3, :3]
        if np.any(Pc[:, 2] <= 0):
            continue
        uv = _project(cell.camera, Pc) + rng.normal(0, noise_px, (len(P), 2))
        inside = ((uv[:, 0] > 0) & (uv[:, 0] < cell.camera.width - 1) & (uv[:, 1] > 0)
                  & (uv[:, 1] < cell.camera.height - 1))
        if inside.sum() >= min_corners:
            out.append(BoardView(f"view{k:02d}", np.asarray(qi, float), P[inside], uv[inside]))
    return out


def board_images(cell: Cell, q, noise: float = 1.0, rng=None, supersample: int = 2):
    """Rendered board views (grey uint8 images) at poses `q`."""
    import cv2

    from ..vision.boards import render_board

    rng = rng or np.random.default_rng(0)
    out = []
    for T in cell.camera_pose(q):
        C = np.linalg.inv(T) @ cell.board_pose  # board in the camera frame
        rv = cv2.Rodrigues(C[:3, :3])[0]
        out.append(render_board(cell.camera, cell.board, rv, C[:3, 3], supersample=supersample,
                                noise=noise, rng=rng))
    return out


def sphere_in_camera(cell: Cell, name: str, q) -> np.ndarray:
    """The true centre of sphere `name` in the true camera frame at poses `q`, (m, 3) [mm]."""
    T = cell.camera_pose(q)
    c = cell.spheres[name]
    return np.einsum("mji,mj->mi", T[:, :3, :3], c - T[:, :3, 3])


def sphere_images(cell: Cell, name: str, q, noise: float = 2.0, blur: float = 0.6, rng=None):
    """Rendered images of sphere `name` at poses `q` (the analytic renderer)."""
    from ..vision.render import render_sphere

    rng = rng or np.random.default_rng(0)
    return [render_sphere(cell.camera, c, cell.diameter, noise_sigma=noise, blur_sigma=blur,
                          rng=rng) for c in sphere_in_camera(cell, name, q)]


def hand_held_pose(board, rng, xy=(15.0, 10.0), z=(540.0, 600.0)):
    """``(rvec, tvec)`` of a hand-held view of `board`: tilted 15-40 deg about a random, mostly
    in-plane axis, its centre up to `xy` [mm] off the optical axis at `z` [mm]."""
    import cv2

    x0, y0, x1, y1 = board.extent()
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    axis = rng.normal(size=3)
    axis[2] *= 0.3
    rv = axis / np.linalg.norm(axis) * np.radians(rng.uniform(15, 40))
    R = cv2.Rodrigues(rv)[0]
    tv = np.array([rng.uniform(-xy[0], xy[0]), rng.uniform(-xy[1], xy[1]),
                   rng.uniform(*z)]) - R @ centre
    return rv, tv


def gauge_far_ends(P, kind, group, length) -> np.ndarray:
    """`P` (m, 3) [mm] with the second point of every gauge pair (``distance`` rows, one
    group each) moved to the gauge's `length` from the first, towards where it was: the
    gauge has its length exactly."""
    P = np.array(P, float)
    kind, group = np.asarray(kind), np.asarray(group)
    for g in dict.fromkeys(group[kind == "distance"]):
        i, j = np.flatnonzero((group == g) & (kind == "distance"))[:2]
        u = (P[j] - P[i]) / np.linalg.norm(P[j] - P[i])
        P[j] = P[i] + float(length[i]) * u
    return P
