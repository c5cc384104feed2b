"""Hand-eye: where the camera sits on the flange, from board views with their joint angles.

A flange camera sees a fixed chessboard or ChArUco board from several poses.
With ``F_i`` the flange frame of view ``i`` (the nominal arm at its recorded
joints), ``X`` the camera on the flange and ``Y`` the board in the base frame,
every board corner ``P`` projects to ``pi(X^-1 F_i^-1 Y P)`` in view ``i``.

1. Each view's board pose (``cv2.solvePnP``) and OpenCV's hand-eye solvers
   (``cv2.calibrateHandEye``: Tsai, Park, Horaud, Andreff, Daniilidis;
   ``cv2.calibrateRobotWorldHandEye``: Shah, Li) give starts for ``X``.
2. The start with the lowest reprojection error is refined on the corners
   themselves (``scipy.optimize.least_squares`` over the 12 unknowns of ``X``
   and ``Y`` and the focal lengths ``fx, fy``; the principal point and the
   distortion fixed). The focal lengths set the scale of every board distance,
   so an error of ``df / f`` puts the mount ``D df / f`` off along the optical
   axis (1.4 mm for 0.27 % at a board 530 mm away); the arm's known motion
   between the views fixes that scale (to 0.02 %, one std, in the closed loop's
   640 x 480 cell, where 8 hand-held views left 0.11 %), held by the camera
   file's own std (``focal_std``) as a prior. The corner noise is estimated from
   the residuals; the covariance is ``s^2 (J^T J)^-1``, plus what the arm's
   own uncertainty gives (:mod:`symcal.vision.handeye_arm`).
3. The views' condition: the spread of the flange's orientation about its
   three principal axes. Rotations about a single axis leave the mount's
   translation along it free (Tsai and Lenz's degeneracy), so a view set whose
   second spread is below :data:`MIN_SPREAD_DEG` gets the verdict ``poor
   views`` with what to add, as does one whose mount std (at the corner
   noise of a sharp board, :data:`CORNER_NOISE_PX`) is not well inside the
   solve's deviation bounds (:func:`mount_std_limits`). Corners that scatter
   far more than that noise say the nominal arm is off: verdict ``arm
   errors``, the mount a start for a calibration, after which the step runs
   again on the calibrated arm.

The mount is also given in the model's ``[tool]`` form (:mod:`symcal.vision.toolform`).
Units: mm and degrees outside, radians inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .camera import Camera
from .render import distort_normalized

__all__ = ["BoardView", "HandEyeResult", "hand_eye", "MIN_SPREAD_DEG", "MIN_VIEWS", "CORNER_NOISE_PX",
           "METHODS", "mount_std_limits", "view_spread"]

#: The second-largest rms spread [deg] of the flange's orientation a view set needs:
#: rotations about two distinct axes (Tsai and Lenz). Below it the mount is not determined.
MIN_SPREAD_DEG = 5.0
#: Views the hand-eye step needs at least (three give two relative motions).
MIN_VIEWS = 3
#: Corner noise [px] a view set is judged at: sub-pixel corners of a sharp board are
#: 0.05-0.3 px; more scatter than twice this is the arm's (or wrong joints).
CORNER_NOISE_PX = 0.3
#: OpenCV's hand-eye solvers, by name.
METHODS = ("tsai", "park", "horaud", "andreff", "daniilidis", "shah", "li")


@dataclass(frozen=True)
class BoardView:
    """One board view: its joint angles and the corners found.

    Attributes
    ----------
    name : str
    q : ndarray, shape (n_joints,), [deg]
    object_points : ndarray, shape (n, 3), [mm]
        Corners in the board frame.
    image_points : ndarray, shape (n, 2), [px]
    """

    name: str
    q: np.ndarray
    object_points: np.ndarray
    image_points: np.ndarray


@dataclass
class HandEyeResult:
    """Outcome of :func:`hand_eye`.

    Attributes
    ----------
    X : ndarray, shape (4, 4), [mm]
        The camera frame in the flange frame (optical centre, z the optical axis).
    Y : ndarray, shape (4, 4), [mm]
        The board frame in the base frame.
    cov : ndarray, shape (12, 12)
        Covariance of the refinement's unknowns: the mount's rotation [rad] and
        translation [mm] in the flange frame, then the board's in the base frame.
    std : dict
        ``{"x", "y", "z"}`` [mm] and ``{"rx", "ry", "rz"}`` [deg] of the mount,
        in the flange frame, and ``board_*`` the same of the board; ``fx, fy``
        [px] of the refined focal lengths. The arm's uncertainty is in them
        (and in `cov`); ``extra["std_views"]`` and ``extra["cov_views"]`` are the
        views' part alone.
    rms_px, sigma_px : float
        Reprojection rms of the refined fit, and the corner noise it implies
        (the rms corrected for the degrees of freedom) [px].
    per_view_rms_px : dict
    methods : dict
        ``{method: {"rotation_deg", "translation_mm", "rms_px"}}``: each OpenCV
        start against the refined mount, and its own reprojection rms.
    start : str
        The method the refinement started from.
    spread_deg : ndarray, shape (3,)
        Rms spread of the flange orientations about their principal axes.
    condition : float
        Condition number of the refinement's scaled Jacobian.
    verdict : {"ok", "poor views", "arm errors"}
    reason : str
        What to add when the views are poor; what to do when the corners
        scatter beyond the corner noise, or the arm's uncertainty leaves the
        mount unknown (the arm's errors).
    camera : Camera or None
        The camera with the refined focal lengths (``focal_std``; else the one
        given): measure the spheres with it.
    """

    X: np.ndarray
    Y: np.ndarray
    cov: np.ndarray
    std: dict
    rms_px: float
    sigma_px: float
    per_view_rms_px: dict
    methods: dict
    start: str
    spread_deg: np.ndarray
    condition: float
    verdict: str
    reason: str
    n_corners: int = 0
    extra: dict = field(default_factory=dict)
    camera: object = None

    @property
    def ok(self) -> bool:
        return self.verdict == "ok"


# -- small SE(3) helpers --------------------------------------------------------------
def _rot(rv):
    import cv2

    return cv2.Rodrigues(np.asarray(rv, float).reshape(3))[0]


def _rvec(R):
    import cv2

    return cv2.Rodrigues(np.asarray(R, float))[0].ravel()


def _T(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.asarray(t, float).ravel()
    return T


def _inv(T):
    R, t = T[:3, :3], T[:3, 3]
    return _T(R.T, -R.T @ t)


def _difference(A, B):
    """Rotation angle [deg] and translation distance [mm] between two frames."""
    dR = A[:3, :3].T @ B[:3, :3]
    ang = math.degrees(math.acos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
    return ang, float(np.linalg.norm(A[:3, 3] - B[:3, 3]))


def _mean_frame(Ts):
    """The chordal mean of frames (rotation by SVD of the summed matrices)."""
    U, _, Vt = np.linalg.svd(sum(T[:3, :3] for T in Ts))
    R = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    return _T(R, np.mean([T[:3, 3] for T in Ts], axis=0))


# -- geometry of the views ---------------------------------------------------------------
def view_spread(F) -> np.ndarray:
    """Rms spread [deg] of flange orientations about their principal axes, largest first.

    Parameters
    ----------
    F : ndarray, shape (n_views, 4, 4)
    """
    M = _mean_frame(list(F))[:3, :3]
    w = np.array([_rvec(M.T @ T[:3, :3]) for T in F])
    s = np.linalg.svd(w - w.mean(axis=0), compute_uv=False) / math.sqrt(len(F))
    return np.degrees(np.pad(s, (0, 3 - len(s))))


def mount_std_limits(model) -> tuple:
    """The largest mount std ``(mm, deg)`` that counts as known: a tenth of the solve's
    default deviation bounds at three std (the solve then starts well inside them)."""
    length, angle = model.default_bounds
    return length / 30.0, angle / 30.0


# -- projection and the refinement ------------------------------------------------------------
def _project(camera: Camera, P, scale=(1.0, 1.0)):
    """Pixels of camera-frame points `P` (n, 3) [mm] with OpenCV's distortion model
    (the focal lengths times `scale`)."""
    x, y = P[:, 0] / P[:, 2], P[:, 1] / P[:, 2]
    xd, yd = distort_normalized(x, y, camera.dist)
    K = camera.K
    fx, fy = K[0, 0] * scale[0], K[1, 1] * scale[1]
    return np.column_stack([fx * xd + K[0, 1] * yd + K[0, 2], fy * yd + K[1, 2]])


def _apply(X0, Y0, d):
    """``X, Y`` perturbed by `d` (12,): rotation vectors and translations on the left."""
    X = _T(_rot(d[0:3]) @ X0[:3, :3], X0[:3, 3] + d[3:6])
    Y = _T(_rot(d[6:9]) @ Y0[:3, :3], Y0[:3, 3] + d[9:12])
    return X, Y


def _residuals(d, X0, Y0, Finv, views, camera):
    """Corner residuals [px]; ``d[12:14]``, when there, scale the focal lengths by
    ``1 + d[12]``, ``1 + d[13]``."""
    X, Y = _apply(X0, Y0, d)
    scale = (1.0 + d[12], 1.0 + d[13]) if len(d) > 12 else (1.0, 1.0)
    Xinv = _inv(X)
    out = []
    for Fi, v in zip(Finv, views):
        T = Xinv @ Fi @ Y
        P = v.object_points @ T[:3, :3].T + T[:3, 3]
        out.append((_project(camera, P, scale) - v.image_points).ravel())
    return np.concatenate(out)


def _board_from_mount(X, F, target2cam):
    return _mean_frame([Fi @ X @ C for Fi, C in zip(F, target2cam)])


def _check_views(views, n_joints):
    if len(views) < MIN_VIEWS:
        raise InputError(f"the board was found in {len(views)} views; hand-eye needs at least "
                         f"{MIN_VIEWS} (15 to 25 at varied tilts are usual)")
    for v in views:
        if np.shape(v.q) != (n_joints,):
            raise InputError(f"{v.name}: {np.size(v.q)} joint angles, the model has {n_joints}")


def hand_eye(views, camera: Camera, model, p_file=None, methods=METHODS,
             corner_noise: float = CORNER_NOISE_PX, focal_std=None,
             arm_cov: dict | None = None) -> HandEyeResult:
    """The camera's pose on the flange and the board's in the base frame.

    Parameters
    ----------
    views : list of BoardView
    camera : Camera
        Its calibration (the principal point and distortion fixed here).
    model : RobotModel
        The arm (its nominal values, or `p_file`); its tool is not used.
    p_file : ndarray, shape (n_params,), [mm, deg], optional
    methods : tuple of str
        OpenCV methods to start from (:data:`METHODS`).
    corner_noise : float, [px]
        The corner noise a view set is judged at; corners that scatter more
        than twice it say the arm (or the joints) are off: verdict ``arm errors``.
    focal_std : (float, float), [px], optional
        The std of the camera file's ``fx, fy`` (what ``camera calibrate``
        reports): the focal lengths are refined with the mount, held by that
        Gaussian prior (see the module); the arm's metric motion fixes the scale
        that puts the mount along the optical axis. None: the focal lengths held.
    arm_cov : dict, optional
        ``{"names", "matrix"}`` [mm, deg]: the covariance of the arm's parameters
        (a solve's, with `p_file`); None: the model's declared prior, if any.
        Propagated into the mount's (:mod:`symcal.vision.handeye_arm`).

    Raises
    ------
    InputError
        Fewer than :data:`MIN_VIEWS` views, or none of the methods gave a start.
    """
    from scipy.optimize import least_squares

    from ..kinematics.chain import Chain
    from .handeye_arm import arm_covariance, propagate_arm
    from .handeye_starts import _board_poses, _opencv_starts, consistent_order

    views = list(views)
    _check_views(views, model.n_joints)
    q = np.array([v.q for v in views])
    F = Chain(model).flange_pose(q, p_file)
    Finv = [_inv(T) for T in F]
    views, flipped = consistent_order(views, F, camera)
    target2cam = _board_poses(views, camera)
    starts = _opencv_starts(F, target2cam, methods)
    if not starts:
        raise InputError("no hand-eye method gave a mount (check that the joints belong to "
                         "the images and are in degrees)")
    zero = np.zeros(12)
    rms = {}
    for m, X in starts.items():
        Y = _board_from_mount(X, F, target2cam)
        r = _residuals(zero, X, Y, Finv, views, camera)
        rms[m] = float(np.sqrt(np.mean(r ** 2)))
    best = min(rms, key=rms.get)
    X0 = starts[best]
    Y0 = _board_from_mount(X0, F, target2cam)
    x_scale = np.r_[[1e-3] * 3, [1.0] * 3, [1e-3] * 3, [1.0] * 3]
    sol = least_squares(_residuals, zero, args=(X0, Y0, Finv, views, camera), method="lm",
                        x_scale=x_scale)
    sol, fun = _with_focal(sol, X0, Y0, Finv, views, camera, focal_std, x_scale)
    X, Y = _apply(X0, Y0, sol.x)
    names, C = arm_covariance(model, arm_cov if p_file is not None else None)
    cov_arm = propagate_arm(fun, sol.x, sol.jac, model, p_file, q, names, C)
    out = _summarise(sol, X, Y, views, camera, F, starts, rms, best, model, corner_noise,
                     cov_arm)
    out.extra["reversed_views"] = flipped
    out.camera = camera
    out.extra["camera_in"] = camera.K
    if focal_std is not None:
        K = camera.K.copy()
        K[0, 0] *= 1.0 + sol.x[12]
        K[1, 1] *= 1.0 + sol.x[13]
        out.camera = Camera(K, camera.dist, camera.width, camera.height)
    return out


def _with_focal(sol, X0, Y0, Finv, views, camera, focal_std, x_scale):
    """The refinement again with the focal lengths free under their prior (`focal_std`
    [px], its rows weighted by the corners' rms), or as it is; and its residual function
    ``fun(u, Finv)``."""
    from scipy.optimize import least_squares

    def fun(u, Fi):
        r = _residuals(u, X0, Y0, Fi, views, camera)
        return r if focal_std is None else np.r_[r, w * u[12:]]

    if focal_std is None:
        return sol, fun
    w = float(np.sqrt(np.mean(sol.fun ** 2))) * camera.K[[0, 1], [0, 1]] / np.asarray(
        focal_std, float)
    sol = least_squares(lambda u: fun(u, Finv), np.r_[sol.x, 0.0, 0.0], method="lm",
                        x_scale=np.r_[x_scale, 1e-3, 1e-3])
    return sol, fun


def _summarise(sol, X, Y, views, camera, F, starts, rms, best, model, corner_noise,
               cov_arm) -> HandEyeResult:
    from .handeye_arm import arm_verdict, views_verdict

    n_res = 2 * sum(len(v.object_points) for v in views)
    r, n_par = sol.fun[:n_res], len(sol.x)
    sigma = float(np.sqrt(np.sum(r ** 2) / max(n_res - n_par, 1)))
    J = sol.jac
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    s = np.linalg.svd(J / scale, compute_uv=False)
    condition = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    cov_views = sigma ** 2 * np.linalg.pinv(J.T @ J)
    cov = cov_views + cov_arm
    std, std_views = _std_dict(cov, camera), _std_dict(cov_views, camera)
    per_view, k = {}, 0
    for v in views:
        m = 2 * len(v.object_points)
        per_view[v.name] = float(np.sqrt(np.mean(r[k:k + m] ** 2)))
        k += m
    methods = {}
    for m, Xm in starts.items():
        ang, dist = _difference(Xm, X)
        methods[m] = {"rotation_deg": ang, "translation_mm": dist, "rms_px": rms[m]}
    spread = view_spread(F)
    # the std the views' geometry gives (the focal lengths held: a scale the views may leave
    # to the camera file is in `std`, not a fault of the views) at the corner noise of a sharp
    # board (the scatter beyond it is the arm's, judged below)
    cov_geom = sigma ** 2 * np.linalg.pinv(J[:, :12].T @ J[:, :12])
    geometric = {k: v * min(1.0, corner_noise / sigma)
                 for k, v in _std_dict(cov_geom, camera).items()}
    verdict, reason = views_verdict(spread, geometric, condition, model, len(views))
    if verdict == "ok" or reason.startswith("the mount's std"):
        verdict, reason = arm_verdict(verdict, reason, sigma, corner_noise,
                                      _std_dict(cov_arm, camera), model)
    return HandEyeResult(X, Y, cov, std, float(np.sqrt(np.mean(r ** 2))), sigma, per_view,
                         methods, best, spread, condition, verdict, reason,
                         n_corners=n_res // 2,
                         extra={"std_views": std_views, "cov_views": cov_views})


def _std_dict(cov, camera) -> dict:
    """The std of the refinement's unknowns by name [mm, deg, px] (see :class:`HandEyeResult`)."""
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    names = ("rx", "ry", "rz", "x", "y", "z")
    std = {n: float(math.degrees(v) if n.startswith("r") else v) for n, v in zip(names, sd[:6])}
    std.update({f"board_{n}": float(math.degrees(v) if n.startswith("r") else v)
                for n, v in zip(names, sd[6:12])})
    if len(sd) > 12:
        std["fx"], std["fy"] = float(sd[12] * camera.K[0, 0]), float(sd[13] * camera.K[1, 1])
    return std
