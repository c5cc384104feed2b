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


CAMERA_KEYS = ("camera_matrix", "distortion_coefficients", "image_width", "image_height")


def camera_from_file(path) -> Camera:
    """Read ``camera_matrix``, ``distortion_coefficients``, ``image_width`` and
    ``image_height`` from OpenCV's calibration output.

    YAML (OpenCV's FileStorage layout) is read with PyYAML, JSON with
    :mod:`json`; both take OpenCV's matrix layout (``rows, cols, dt, data``)
    or plain (nested) lists.

    Parameters
    ----------
    path : str or path
        The camera file (``symcal camera calibrate --out``).

    Raises
    ------
    InputError
        Naming the file and the missing or malformed key (for JSON, also the
        line and column of a syntax error).
    """
    from .._io import read_input_bytes

    path = Path(path)
    data = read_input_bytes(path, "camera file (OpenCV YAML or JSON)")
    if not data.strip():
        raise InputError(f"{path}: the camera file is empty")
    if b"\x00" in data:
        raise InputError(f"{path}: binary data (NUL byte), not an OpenCV YAML or JSON camera file")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start}), not a camera file") from None
    values = (_read_json_camera(path) if text.lstrip().startswith("{")
              else _read_yaml_camera(path, text))
    return _camera_from_values(values, path)


def _read_json_camera(path) -> dict:
    from .._io import read_json

    return _values_from_mapping(read_json(path, "a camera JSON file"), path)


def _as_array(v, path, key) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{path}: {key}: expected numbers, got {_short(v)}") from None
    return a


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _read_yaml_camera(path, text: str) -> dict:
    """OpenCV's FileStorage YAML, parsed with PyYAML.

    ``cv2.FileStorage`` itself aborts the process on some malformed files, so
    it never sees user input: the ``%YAML:1.0`` directive is dropped and the
    ``!!opencv-matrix`` tag read as a plain mapping.
    """
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def matrix(loader, node):
        return loader.construct_mapping(node, deep=True) if isinstance(node, yaml.MappingNode) \
            else loader.construct_object(node)

    for tag in ("tag:yaml.org,2002:opencv-matrix", "tag:yaml.org,2002:opencv-nd-matrix"):
        Loader.add_constructor(tag, matrix)
    lines = text.splitlines()
    if lines and lines[0].startswith("%YAML"):
        lines[0] = ""  # OpenCV writes "%YAML:1.0", which is not a valid directive
    try:
        data = yaml.load("\n".join(lines), Loader=Loader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f", line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "malformed YAML"
        raise InputError(f"{path}{where}: not an OpenCV calibration file ({problem})") from None
    except (ValueError, TypeError, RecursionError) as exc:
        raise InputError(f"{path}: not an OpenCV calibration file ({type(exc).__name__})") from None
    return _values_from_mapping(data, path)


def _values_from_mapping(data, path) -> dict:
    """The four camera keys from a parsed YAML or JSON document, as arrays."""
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping with the keys {', '.join(CAMERA_KEYS)}")
    out = {}
    for key in CAMERA_KEYS:
        if key not in data:
            raise InputError(f"{path}: missing key {key!r} (a camera file has "
                             f"{', '.join(CAMERA_KEYS)})")
        v = data[key]
        if isinstance(v, dict):  # an opencv-matrix: rows, cols, dt, data
            if not isinstance(v.get("data"), list):
                raise InputError(f"{path}: {key}: expected an opencv-matrix with a 'data' list")
            v = v["data"]
        if isinstance(v, bool) or (isinstance(v, list) and any(isinstance(x, bool) for x in v)):
            raise InputError(f"{path}: {key}: expected numbers, got {_short(v)}")
        out[key] = _as_array(v, path, key)
    return out


def _camera_from_values(values: dict, path) -> Camera:
    K = values["camera_matrix"]
    if K.size != 9:
        raise InputError(f"{path}: camera_matrix: expected 3x3, got {K.size} values")
    K = K.reshape(3, 3)
    dist = values["distortion_coefficients"].ravel()
    size = {}
    for key in ("image_width", "image_height"):
        v = values[key]
        if v.size != 1 or not np.isfinite(v).all() or not float(v.ravel()[0]) > 0 \
                or float(v.ravel()[0]) != int(float(v.ravel()[0])):
            raise InputError(f"{path}: {key}: expected a positive integer, got "
                             f"{_short(v.tolist())}")
        size[key] = int(float(v.ravel()[0]))
    if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(f"{path}: camera_matrix: focal lengths must be positive and finite")
    if not np.all(np.isfinite(dist)):
        raise InputError(f"{path}: distortion_coefficients: expected finite numbers")
    if dist.size not in (4, 5, 8, 12, 14):
        raise InputError(f"{path}: distortion_coefficients: expected 4, 5, 8, 12 or 14 values, "
                         f"got {dist.size}")
    return Camera(K, dist, size["image_width"], size["image_height"])


def camera_to_file(camera: Camera, path) -> None:
    """Write a camera file as ``cv2.FileStorage`` does (the format from the suffix), atomically."""
    import cv2

    from .._io import atomic_path

    path = Path(path)
    with atomic_path(path, suffix=path.suffix or ".yaml") as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", int(camera.width))
        fs.write("image_height", int(camera.height))
        fs.write("camera_matrix", camera.K)
        fs.write("distortion_coefficients", camera.dist.reshape(1, -1))
        fs.release()
