"""Calibration targets: chessboard and ChArUco specs, their corners in an image, and
synthetic views of them.

- ``chessboard:COLSxROWS:SQUARE_MM``: ``COLSxROWS`` counts *inner* corners, as
  OpenCV's ``patternSize`` does (``cv2.findChessboardCornersSB``, the
  sector-based detector, sub-pixel by construction). The whole board must be
  in view.
- ``charuco:COLSxROWS:SQUARE_MM:MARKER_MM[:DICT][:legacy]``: ``COLSxROWS``
  counts *squares*, as ``cv2.aruco.CharucoBoard`` does; ``DICT`` is the ArUco
  dictionary (``4X4_50`` ... ``7X7_1000``, ``ARUCO_ORIGINAL``; default
  ``6X6_250``, OpenCV's tutorial board). Each marker names its corners, so a
  view may show part of the board. ``legacy``: the pattern of OpenCV before
  4.6 and of generators that follow it (calib.io), which differs for an even
  number of rows.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .camera import Camera

__all__ = ["Board", "CharucoBoard", "MIN_CHARUCO_CORNERS", "board_from_spec", "find_corners",
           "render_board"]

_SPEC = re.compile(r"^chessboard:(\d+)x(\d+):([0-9.eE+-]+)$")
_CHARUCO = re.compile(r"^charuco:(\d+)x(\d+):([^:]+):([^:]+)((?::[A-Za-z0-9_]+)*)$")
#: corners a ChArUco view needs to count (fewer hold too little of the camera)
MIN_CHARUCO_CORNERS = 6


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

    @property
    def name(self) -> str:
        return f"{self.cols}x{self.rows} chessboard"

    def extent(self):
        """The printed board in the board frame, ``(x0, y0, x1, y1)`` [mm]: its squares and
        one square of white margin round them."""
        q = self.square
        return (-2 * q, -2 * q, (self.cols + 1) * q, (self.rows + 1) * q)

    def pattern(self, x, y) -> np.ndarray:
        """True where the board is white at board-frame points `x`, `y` [mm]."""
        a = np.floor(x / self.square + 1.0)
        b = np.floor(y / self.square + 1.0)
        inside = (a >= 0) & (a <= self.cols) & (b >= 0) & (b <= self.rows)
        return ((a + b) % 2 == 1) | ~inside

    def find(self, image):
        """``(object_points, image_points)`` of the board in a grey image, or why not (str)."""
        corners = find_corners(image, self)
        return f"no {self.name} found" if corners is None else (self.object_points(), corners)


@dataclass(frozen=True)
class CharucoBoard:
    """A ChArUco target: a chessboard with an ArUco marker in every white square.

    Attributes
    ----------
    cols, rows : int
        Squares along the board's x and y (``cv2.aruco.CharucoBoard``'s size).
    square, marker : float, [mm]
        Square and marker side.
    dictionary : str
        ArUco dictionary name without ``DICT_`` (``"6X6_250"``).
    legacy : bool
        OpenCV's pattern before 4.6 (``setLegacyPattern``).
    """

    cols: int
    rows: int
    square: float
    marker: float
    dictionary: str = "6X6_250"
    legacy: bool = False

    @property
    def name(self) -> str:
        return f"{self.cols}x{self.rows} ChArUco board ({self.dictionary})"

    @functools.cached_property
    def cv(self):
        """The ``cv2.aruco.CharucoBoard`` (built once per board)."""
        import cv2

        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, "DICT_" + self.dictionary))
        b = cv2.aruco.CharucoBoard((self.cols, self.rows), self.square, self.marker, d)
        b.setLegacyPattern(self.legacy)
        return b

    def object_points(self) -> np.ndarray:
        """Every inner corner in the board frame, by id, shape (n, 3), [mm]."""
        return np.asarray(self.cv.getChessboardCorners(), np.float32)

    def extent(self):
        """One square of white margin round the printed squares (a marker's quiet zone)."""
        return (-self.square, -self.square, (self.cols + 1) * self.square,
                (self.rows + 1) * self.square)

    def pattern(self, x, y, px_per_square: int = 64) -> np.ndarray:
        """True where the board is white at board-frame points `x`, `y` [mm]: OpenCV's own
        drawing of the board (``generateImage``), looked up at `px_per_square`."""
        img = self.cv.generateImage((self.cols * px_per_square, self.rows * px_per_square),
                                      marginSize=0, borderBits=1)
        i = np.floor(y / self.square * px_per_square).astype(int)
        j = np.floor(x / self.square * px_per_square).astype(int)
        inside = (i >= 0) & (i < img.shape[0]) & (j >= 0) & (j < img.shape[1])
        out = np.ones(np.shape(x), bool)
        out[inside] = img[i[inside], j[inside]] > 127
        return out

    def find(self, image):
        """``(object_points, image_points)`` of the corners its markers name, or why not (str):
        fewer than :data:`MIN_CHARUCO_CORNERS` corners, or all on one line."""
        import cv2

        board = self.cv
        corners, ids, _, marker_ids = cv2.aruco.CharucoDetector(board).detectBoard(image)
        if ids is None or len(ids) < MIN_CHARUCO_CORNERS or \
                board.checkCharucoCornersCollinear(ids):
            return self._why_not(0 if marker_ids is None else len(marker_ids))
        obj, img = board.matchImagePoints(corners, ids)
        obj = np.asarray(obj, np.float32).reshape(-1, 3)
        img = np.asarray(img, np.float32).reshape(-1, 1, 2)
        # Refine on the saddle point, in a window that stays inside the quiet zone
        # between the corner's squares and the markers: (square - marker) / 2.
        d_obj = np.linalg.norm(obj[:, None, :2] - obj[None, :, :2], axis=2)
        a, b = np.nonzero(np.isclose(d_obj, self.square, rtol=1e-3))
        if len(a):
            pitch = float(np.median(np.linalg.norm(img[a, 0] - img[b, 0], axis=1)))
            # half the quiet zone: room for foreshortening and blur before a marker's edge
            half = int(np.clip(np.floor(pitch * (self.square - self.marker) / (4 * self.square)),
                               2, 15))
            criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
            img = cv2.cornerSubPix(image, img, (half, half), (-1, -1), criteria)
        return obj, img

    def _why_not(self, seen: int) -> str:
        if seen == 0:
            return f"no marker of the {self.name} found (check the dictionary)"
        hint = ("; with an even number of rows, try the other pattern (':legacy' in --board, "
                "or without it)" if self.rows % 2 == 0 else "")
        return (f"{seen} markers of the {self.name} found, but fewer than {MIN_CHARUCO_CORNERS} "
                f"corners (or all on one line): check COLSxROWS (squares along the board's x, "
                f"then y){hint}")


def board_from_spec(spec: str):
    """``"chessboard:9x6:25"`` -> :class:`Board`; ``"charuco:7x5:20:15"`` -> :class:`CharucoBoard`.

    Parameters
    ----------
    spec : str
        ``chessboard:COLSxROWS:SQUARE_MM`` (inner corners) or
        ``charuco:COLSxROWS:SQUARE_MM:MARKER_MM[:DICT][:legacy]`` (squares) [mm]."""
    spec = spec.strip()
    if spec.startswith("charuco:"):
        return _charuco_from_spec(spec)
    m = _SPEC.match(spec)
    if not m:
        raise InputError(f"--board {spec!r}: expected chessboard:COLSxROWS:SQUARE_MM with the "
                         "inner-corner counts, e.g. chessboard:9x6:25, or "
                         "charuco:COLSxROWS:SQUARE_MM:MARKER_MM with the square counts")
    cols, rows = int(m.group(1)), int(m.group(2))
    square = _positive(m.group(3), spec, "SQUARE_MM")
    if cols < 2 or rows < 2 or cols == rows:
        raise InputError(f"--board {spec!r}: need at least 2x2 inner corners, and COLS != ROWS "
                         "so that the board's orientation is unambiguous")
    return Board(cols, rows, square)


def _positive(text, spec, what) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"--board {spec!r}: {what} must be a number (mm), got {text!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise InputError(f"--board {spec!r}: {what} must be positive (mm)")
    from ..measurements.units import check_value
    check_value(v, "square", f"--board {spec}: {what}")
    return v


def _charuco_from_spec(spec: str) -> CharucoBoard:
    import cv2

    m = _CHARUCO.match(spec)
    if not m:
        raise InputError(f"--board {spec!r}: expected charuco:COLSxROWS:SQUARE_MM:MARKER_MM"
                         "[:DICT][:legacy] with the square counts, e.g. charuco:7x5:20:15:6X6_250")
    cols, rows = int(m.group(1)), int(m.group(2))
    square = _positive(m.group(3), spec, "SQUARE_MM")
    marker = _positive(m.group(4), spec, "MARKER_MM")
    extra = [t for t in m.group(5).split(":") if t]
    legacy = any(t.lower() == "legacy" for t in extra)
    dicts = [t.upper().removeprefix("DICT_") for t in extra if t.lower() != "legacy"]
    if len(dicts) > 1:
        raise InputError(f"--board {spec!r}: more than one dictionary ({', '.join(dicts)})")
    name = dicts[0] if dicts else "6X6_250"
    known = sorted({k[5:].upper() for k in dir(cv2.aruco)
                    if k.startswith("DICT_") and "APRILTAG" not in k})
    if name not in known:
        raise InputError(f"--board {spec!r}: unknown ArUco dictionary {name!r}; "
                         f"one of {', '.join(known)}")
    if cols < 3 or rows < 3:
        raise InputError(f"--board {spec!r}: need at least 3x3 squares")
    if marker >= square:
        raise InputError(f"--board {spec!r}: the marker ({marker:g} mm) must be smaller than "
                         f"the square ({square:g} mm)")
    n_markers = (cols * rows) // 2
    size = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, "DICT_" + name)).bytesList.shape[0]
    if n_markers > size:
        raise InputError(f"--board {spec!r}: {n_markers} markers, but {name} has only {size}")
    return CharucoBoard(cols, rows, square, marker, name, legacy)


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


def render_board(camera: Camera, board, rvec, tvec, supersample: int = 3,
                 blur: float = 0.8, noise: float = 0.0, rng=None) -> np.ndarray:
    """A synthetic grey view of `board` (with its white margin), uint8.

    Every pixel is supersampled; each sample's distorted image point is mapped
    to its undistorted ray (:func:`symcal.vision.render.undistort_normalized`
    at the pixel centres, independent of OpenCV, interpolated bilinearly
    between them) and intersected with the board plane, where the board's own
    pattern (:meth:`Board.pattern`) says black or white.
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
    x0, y0, x1, y1 = board.extent()
    u, v = local[:, 0], local[:, 1]
    on = (lam > 0) & (u >= x0) & (u < x1) & (v >= y0) & (v < y1)
    white = np.ones(u.shape, bool)
    white[on] = board.pattern(u[on], v[on])
    value = np.where(white, 230.0, 25.0)
    value = np.where(on, value, 128.0)  # grey outside the board's white margin
    img = value.reshape(camera.height, s, camera.width, s).mean(axis=(1, 3))
    if blur:  # a lens's point spread: also hides the residual staircase of the sampling
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if noise:
        img = img + (rng or np.random.default_rng(0)).normal(0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
