"""Camera calibration from chessboard views: a thin wrapper over OpenCV.

``symcal camera calibrate --board chessboard:COLSxROWS:SQUARE_MM IMAGES --out cam.yaml``
finds the inner corners of every view (``cv2.findChessboardCornersSB``, the
sector-based detector, which is sub-pixel by construction), runs
``cv2.calibrateCamera`` and writes OpenCV's own FileStorage file: the camera
file that ``symcal measure`` reads. ``COLSxROWS`` counts *inner* corners, as
OpenCV's ``patternSize`` does.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .camera import Camera

__all__ = ["Board", "board_from_spec", "CalibrationResult", "calibrate_camera",
           "find_corners", "render_chessboard", "write_camera_file"]

_SPEC = re.compile(r"^chessboard:(\d+)x(\d+):([0-9.eE+-]+)$")


@dataclass(frozen=True)
class Board:
    """A chessboard target.

    Attributes
    ----------
    cols, rows : int
        Inner corners along the board's x and y.
    square : float, [mm]
    """

    cols: int
    rows: int
    square: float

    def object_points(self) -> np.ndarray:
        """Inner corners in the board frame, shape (cols * rows, 3), [mm], row-major."""
        j, i = np.mgrid[0:self.rows, 0:self.cols]
        return np.column_stack([i.ravel() * self.square, j.ravel() * self.square,
                                np.zeros(i.size)]).astype(np.float32)


def board_from_spec(spec: str) -> Board:
    """``"chessboard:9x6:25"`` -> :class:`Board` (inner corners, square in mm)."""
    m = _SPEC.match(spec.strip())
    if not m:
        raise InputError(f"--board {spec!r}: expected chessboard:COLSxROWS:SQUARE_MM with the "
                         "inner-corner counts, e.g. chessboard:9x6:25")
    cols, rows = int(m.group(1)), int(m.group(2))
    try:
        square = float(m.group(3))
    except ValueError:
        raise InputError(f"--board {spec!r}: SQUARE_MM must be a number") from None
    if cols < 2 or rows < 2 or cols == rows:
        raise InputError(f"--board {spec!r}: need at least 2x2 inner corners, and COLS != ROWS "
                         "so that the board's orientation is unambiguous")
    if not (np.isfinite(square) and square > 0):
        raise InputError(f"--board {spec!r}: the square size must be positive (mm)")
    return Board(cols, rows, square)


def find_corners(image: np.ndarray, board: Board):
    """Sub-pixel inner corners of `board` in a grey image, shape (n, 1, 2), or None."""
    import cv2

    flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    found, corners = cv2.findChessboardCornersSB(image, (board.cols, board.rows), flags=flags)
    if not found:
        return None
    corners = corners.reshape(-1, 1, 2).astype(np.float32)
    # Refine on the saddle point (a window well inside one square).
    spacing = np.median(np.linalg.norm(np.diff(corners[:, 0], axis=0), axis=1))
    half = int(np.clip(0.3 * spacing, 3, 15))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    return cv2.cornerSubPix(image, corners, (half, half), (-1, -1), criteria)


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate_camera`.

    Attributes
    ----------
    camera : Camera
    rms_px : float
        OpenCV's reprojection RMS over every corner [px].
    per_view_rms_px : dict
        ``{image: rms}`` of the views used [px].
    failed : list of str
        Images where the board was not found (or that could not be read).
    """

    camera: Camera
    rms_px: float
    per_view_rms_px: dict
    failed: list


def calibrate_camera(images, board: Board, k3: bool = False,
                     progress: bool | None = None) -> CalibrationResult:
    """Calibrate from chessboard views.

    Parameters
    ----------
    images : iterable of str or (name, ndarray)
        Image files, or already loaded grey images with a name.
    board : Board
    k3 : bool
        Also estimate the sixth-order radial term ``k3``. Off by default: for
        ordinary lenses it trades off against ``k2`` and the principal point.

    Raises
    ------
    InputError
        When fewer than 3 views show the board, or the views differ in size.
    """
    import cv2
    from tqdm import tqdm

    from .measure import _read

    obj = board.object_points()
    object_points, image_points, names, failed, size = [], [], [], [], None
    items = list(images)
    for item in tqdm(items, desc="finding corners", unit="image", leave=False,
                     disable=progress is False if progress is not None else None):
        name, img = (item if isinstance(item, tuple) else (str(item), _read(item)))
        if isinstance(img, str):
            failed.append(f"{name}: {img}")
            continue
        if size is None:
            size = (img.shape[1], img.shape[0])
        elif (img.shape[1], img.shape[0]) != size:
            raise InputError(f"{name}: {img.shape[1]}x{img.shape[0]} px, but the first view is "
                             f"{size[0]}x{size[1]} px: all views must come from one camera mode")
        corners = find_corners(img, board)
        if corners is None:
            failed.append(f"{name}: no {board.cols}x{board.rows} chessboard found")
            continue
        object_points.append(obj)
        image_points.append(corners)
        names.append(name)
    if len(names) < 3:
        raise InputError(f"the board was found in {len(names)} of {len(items)} images; "
                         "calibration needs at least 3 views (10 to 20 at varied tilts are usual)")
    flags = 0 if k3 else cv2.CALIB_FIX_K3
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(object_points, image_points, size, None, None,
                                                     flags=flags)
    per_view = {}
    for name, o, ip, r, t in zip(names, object_points, image_points, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        per_view[name] = float(np.sqrt(np.mean(np.sum((proj - ip) ** 2, axis=2))))
    camera = Camera(K, np.asarray(dist).ravel(), size[0], size[1])
    return CalibrationResult(camera, float(rms), per_view, failed)


def write_camera_file(camera: Camera, path, comment: str = "") -> None:
    """Write OpenCV's FileStorage camera file atomically (the format from the suffix)."""
    import cv2

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".yaml",
                               dir=path.parent)
    os.close(fd)
    try:
        fs = cv2.FileStorage(tmp, cv2.FILE_STORAGE_WRITE)
        if comment and path.suffix.lower() != ".json":
            fs.writeComment(comment)
        fs.write("image_width", int(camera.width))
        fs.write("image_height", int(camera.height))
        fs.write("camera_matrix", camera.K)
        fs.write("distortion_coefficients", camera.dist.reshape(1, -1))
        fs.release()
        mask = os.umask(0o022)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def render_chessboard(camera: Camera, board: Board, rvec, tvec, supersample: int = 3,
                      blur: float = 0.8, noise: float = 0.0, rng=None) -> np.ndarray:
    """A synthetic grey view of `board` (one extra square of margin all round), uint8.

    Every pixel is supersampled; each sample's distorted image point is mapped
    to its undistorted ray (:func:`symcal.vision.render.undistort_normalized`
    at the pixel centres, independent of OpenCV, interpolated bilinearly
    between them) and intersected with the board plane.
    """
    import cv2

    from .render import undistort_normalized

    from scipy.ndimage import map_coordinates

    R, _ = cv2.Rodrigues(np.asarray(rvec, float))
    t = np.asarray(tvec, float).ravel()
    s = supersample
    K = camera.K
    # The undistorted ray of every pixel centre (Newton, independent of OpenCV),
    # then bilinear interpolation for the sub-samples: the map is smooth.
    gy, gx = np.mgrid[-1:camera.height + 1, -1:camera.width + 1].astype(float)
    gyd = (gy - K[1, 2]) / K[1, 1]
    gxd = (gx - K[0, 2] - K[0, 1] * gyd) / K[0, 0]
    ux, uy = undistort_normalized(gxd.ravel(), gyd.ravel(), camera.dist)
    ux, uy = ux.reshape(gx.shape), uy.reshape(gx.shape)
    ys, xs = np.mgrid[0:camera.height * s, 0:camera.width * s]
    coords = np.stack([(ys.ravel() + 0.5) / s - 0.5 + 1, (xs.ravel() + 0.5) / s - 0.5 + 1])
    x = map_coordinates(ux, coords, order=1)
    y = map_coordinates(uy, coords, order=1)
    rays = np.column_stack([x, y, np.ones_like(x)])
    n = R[:, 2]  # board normal in the camera frame
    lam = (n @ t) / (rays @ n)
    P = lam[:, None] * rays - t  # camera frame, relative to the board origin
    local = P @ R  # board frame
    a = np.floor(local[:, 0] / board.square + 1.0)
    b = np.floor(local[:, 1] / board.square + 1.0)
    inside = (lam > 0) & (a >= 0) & (a <= board.cols) & (b >= 0) & (b <= board.rows)
    white = ((a + b) % 2 == 1) | ~inside
    border = (a >= -1) & (a <= board.cols + 1) & (b >= -1) & (b <= board.rows + 1) & (lam > 0)
    value = np.where(white, 230.0, 25.0)
    value = np.where(border, value, 128.0)  # grey outside the board's white margin
    img = value.reshape(camera.height, s, camera.width, s).mean(axis=(1, 3))
    if blur:  # a lens's point spread: also hides the residual staircase of the sampling
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if noise:
        img = img + (rng or np.random.default_rng(0)).normal(0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
