"""Camera calibration from chessboard or ChArUco views: a thin wrapper over OpenCV.

``symcal camera calibrate --board SPEC IMAGES --out cam.yaml`` finds the board's
corners in every view (:mod:`symcal.vision.boards`), runs
``cv2.calibrateCameraExtended`` and writes OpenCV's own FileStorage file: the
camera file that ``symcal measure`` reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .boards import Board
from .camera import Camera

__all__ = ["CalibrationResult", "calibrate_camera", "write_camera_file"]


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
    std : dict
        OpenCV's standard deviation of ``fx, fy, cx, cy`` [px] and of the
        distortion terms (``cv2.calibrateCameraExtended``).
    """

    camera: Camera
    rms_px: float
    per_view_rms_px: dict
    failed: list
    std: dict


def calibrate_camera(images, board: Board, k3: bool = False,
                     progress: bool | None = None) -> CalibrationResult:
    """Calibrate from chessboard or ChArUco views.

    Parameters
    ----------
    images : iterable of str or (name, ndarray)
        Image files, or already loaded grey images with a name.
    board : Board or CharucoBoard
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
        found = board.find(img)
        if isinstance(found, str):
            failed.append(f"{name}: {found}")
            continue
        object_points.append(found[0])
        image_points.append(found[1])
        names.append(name)
    if len(names) < 3:
        raise InputError(f"the board was found in {len(names)} of {len(items)} images; "
                         "calibration needs at least 3 views (10 to 20 at varied tilts are usual)"
                         + (f"; first: {failed[0]}" if failed else "")
                         + (_squares_hint(board, img) if not names and items else ""))
    flags = 0 if k3 else cv2.CALIB_FIX_K3
    rms, K, dist, rvecs, tvecs, sd, _, _ = cv2.calibrateCameraExtended(
        object_points, image_points, size, None, None, flags=flags)
    sd = np.asarray(sd).ravel()
    std = dict(zip(("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"), map(float, sd)))
    per_view = {}
    for name, o, ip, r, t in zip(names, object_points, image_points, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        per_view[name] = float(np.sqrt(np.mean(np.sum((proj - ip) ** 2, axis=2))))
    camera = Camera(K, np.asarray(dist).ravel(), size[0], size[1])
    return CalibrationResult(camera, float(rms), per_view, failed, std)


def write_camera_file(camera: Camera, path, comment: str = "") -> None:
    """Write OpenCV's FileStorage camera file atomically (the format from the suffix)."""
    import cv2

    from .._io import atomic_path

    path = Path(path)
    with atomic_path(path, suffix=path.suffix or ".yaml") as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        if comment and path.suffix.lower() != ".json":
            fs.writeComment(comment)
        fs.write("image_width", int(camera.width))
        fs.write("image_height", int(camera.height))
        fs.write("camera_matrix", camera.K)
        fs.write("distortion_coefficients", camera.dist.reshape(1, -1))
        fs.release()


def _squares_hint(board, img) -> str:
    """When no view showed a chessboard of `board`'s size: whether `img` shows one with a
    corner fewer each way (the squares counted, not the inner corners: a 10x7-square board
    is 9x6), as a hint for the message."""
    from dataclasses import replace

    from .boards import Board

    if type(board) is not Board or min(board.cols, board.rows) < 3:
        return ""
    fewer = replace(board, cols=board.cols - 1, rows=board.rows - 1)
    if isinstance(fewer.find(img), str):
        return ""
    return (f" (they show a {fewer.cols}x{fewer.rows} chessboard: its size is the inner "
            f"corners, one fewer than the squares each way: --board "
            f"chessboard:{fewer.cols}x{fewer.rows}:...)")
