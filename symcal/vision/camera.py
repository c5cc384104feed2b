"""The camera: intrinsics and distortion, read from OpenCV's calibration output."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["Camera", "camera_from_file", "camera_to_file"]


@dataclass(frozen=True)
class Camera:
    """A pinhole camera with OpenCV distortion.

    Attributes
    ----------
    K : ndarray, shape (3, 3), [px]
        Camera matrix.
    dist : ndarray, shape (n,)
        OpenCV distortion coefficients ``k1, k2, p1, p2[, k3, ...]``.
    width, height : int, [px]
    """

    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int

    def __post_init__(self):
        K = np.array(self.K, dtype=float).reshape(3, 3)
        d = np.array(self.dist, dtype=float).ravel()
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", d)

    @property
    def f(self) -> float:
        """Mean focal length [px]."""
        return 0.5 * (self.K[0, 0] + self.K[1, 1])

    @classmethod
    def ideal(cls, f=2500.0, width=2048, height=1536, dist=(0.0, 0.0, 0.0, 0.0)):
        """A camera with its principal point at the image centre."""
        K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
        return cls(K, np.array(dist, float), int(width), int(height))


def camera_from_file(path) -> Camera:
    """Read ``camera_matrix``, ``distortion_coefficients``, ``image_width`` and
    ``image_height`` with ``cv2.FileStorage`` (YAML or JSON).

    Raises
    ------
    InputError
        Naming the file and the missing or malformed key.
    """
    import cv2

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such camera file")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise InputError(f"{path}: not an OpenCV calibration file ({exc.err.strip()})") from None
    if not fs.isOpened():
        raise InputError(f"{path}: not an OpenCV calibration file")
    try:
        def mat(key, shape=None):
            node = fs.getNode(key)
            if node.empty():
                raise InputError(f"{path}: missing key {key!r}")
            m = node.mat()
            if m is None:
                raise InputError(f"{path}: {key}: expected a matrix")
            m = np.asarray(m, dtype=float)
            if shape and m.size != int(np.prod(shape)):
                raise InputError(f"{path}: {key}: expected {shape}, got shape {m.shape}")
            return m

        def integer(key):
            node = fs.getNode(key)
            if node.empty():
                raise InputError(f"{path}: missing key {key!r}")
            v = node.real()
            if not v > 0 or v != int(v):
                raise InputError(f"{path}: {key}: expected a positive integer, got {v}")
            return int(v)

        K = mat("camera_matrix", (3, 3)).reshape(3, 3)
        dist = mat("distortion_coefficients").ravel()
        w, h = integer("image_width"), integer("image_height")
    finally:
        fs.release()
    if not (K[0, 0] > 0 and K[1, 1] > 0 and np.all(np.isfinite(K)) and np.all(np.isfinite(dist))):
        raise InputError(f"{path}: camera_matrix: focal lengths must be positive and finite")
    if dist.size not in (4, 5, 8, 12, 14):
        raise InputError(f"{path}: distortion_coefficients: expected 4, 5, 8, 12 or 14 values, "
                         f"got {dist.size}")
    return Camera(K, dist, w, h)


def camera_to_file(camera: Camera, path) -> None:
    """Write a camera file as ``cv2.FileStorage`` does (the format from the suffix)."""
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", int(camera.width))
    fs.write("image_height", int(camera.height))
    fs.write("camera_matrix", camera.K)
    fs.write("distortion_coefficients", camera.dist.reshape(1, -1))
    fs.release()
