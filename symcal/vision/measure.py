"""Batches of images to measurement CSVs and campaigns, and the centring helper."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..measurements.campaign import MIN_POINT_ROWS, Campaign
from ..errors import CampaignError
from .camera import Camera
from .detect import DetectSettings, Measurement, measure_sphere

__all__ = ["measure_images", "measurements_to_csv", "campaign_from_measurements",
           "read_poses", "centring_motion", "MEASUREMENT_COLUMNS"]

MEASUREMENT_COLUMNS = ["image", "x", "y", "z", "edge_rms_px", "status", "n_edge",
                       "naive_x", "naive_y", "naive_z", "std_x", "std_y", "std_z", "blur_px",
                       "rim_fraction", "contrast"]


def _read(path):
    """The image as grey levels, or a status string saying why it cannot be read."""
    import cv2

    p = Path(path)
    if not p.exists():
        return "missing file"
    if not p.is_file():
        return "not a file"
    try:
        data = np.fromfile(str(p), dtype=np.uint8)
    except OSError:
        return "unreadable image"
    if data.size == 0:
        return "empty file"
    img = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)
    return "unreadable image" if img is None else img


def measure_images(paths, camera: Camera, diameter_mm: float,
                   settings: DetectSettings | None = None, progress: bool | None = None):
    """Measure every image; never raises for a bad one.

    Parameters
    ----------
    paths : iterable of path
        The images.
    camera : Camera
        The calibrated camera.
    diameter_mm : float, [mm]
        The sphere's diameter.
    settings : DetectSettings, optional
        As for :func:`measure_sphere`.

    Returns
    -------
    list of (str, Measurement)
    """
    from tqdm import tqdm

    out = []
    for p in tqdm(list(paths), desc="measuring", unit="image", disable=progress is False
                  if progress is not None else None, leave=False):
        img = _read(p)
        m = Measurement(img) if isinstance(img, str) else measure_sphere(
            img, camera, diameter_mm, settings)
        out.append((str(p), m))
    return out


def _f(v):
    return "" if not math.isfinite(v) else repr(float(v))


def measurements_to_csv(results, path) -> None:
    """Write :data:`MEASUREMENT_COLUMNS` atomically, one row per image.

    ``std_x, std_y, std_z`` [mm] are the predicted std of the centre, ``blur_px``
    the rim's blur, ``rim_fraction`` the share of the rim the conic kept,
    ``contrast`` the rim's step in grey levels.
    """
    with atomic_write(path, newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(MEASUREMENT_COLUMNS)
        for name, m in results:
            w.writerow([name, *map(_f, m.xyz), _f(m.edge_rms_px), m.status, m.n_edge,
                        *map(_f, m.naive_xyz), *map(_f, m.std_xyz), _f(m.blur_px),
                        _f(m.rim_fraction), _f(m.contrast)])


def read_poses(path, n_joints: int | None = None):
    """Read ``image,kind,group,q1..qn,length``; returns ``{image: (kind, group, q, length, line)}``."""
    from ..measurements.campaign import _show
    from ..measurements.campaign_csv import csv_table

    path = Path(path)
    line, header, body = csv_table(path, "a poses file")
    nq = len(header) - 4
    expected = ["image", "kind", "group", *[f"q{i}" for i in range(1, nq + 1)], "length"]
    if nq < 1 or header != expected:
        got = ",".join(header)
        why = (": a campaign CSV, for symcal solve --data" if header[:2] == ["kind", "group"]
               else "")
        raise CampaignError("expected the header image,kind,group,q1,...,qN,length (N the "
                            f"robot's joints), got {_show(got, 60)}{why}", str(path), line, 1)
    if n_joints is not None and nq != n_joints:
        raise CampaignError(f"{nq} joint columns but the model has {n_joints} joints",
                            str(path), line)
    out = {}
    for line, r in body:
        if len(r) != len(header):
            raise CampaignError(f"expected {len(header)} fields, got {len(r)}", str(path), line,
                                min(len(r), len(header)) + 1)
        try:
            q = [float(v) for v in r[3:3 + nq]]
        except ValueError:
            bad = next(j for j, v in enumerate(r[3:3 + nq]) if not _isfloat(v))
            raise CampaignError(f"{header[3 + bad]}: {_show(r[3 + bad])} is not a number", str(path),
                                line, 4 + bad) from None
        if not all(math.isfinite(v) for v in q):
            raise CampaignError("joint angles must be finite", str(path), line)
        L = r[-1].strip()
        try:
            length = float(L) if L else math.nan
        except ValueError:
            raise CampaignError(f"length: {_show(L)} is not a number", str(path), line,
                                len(header)) from None
        out[Path(r[0].strip()).name] = (r[1].strip(), r[2].strip(), q, length, line)
    return out


def _isfloat(v):
    try:
        float(v)
        return True
    except ValueError:
        return False


def campaign_from_measurements(results, poses: dict, source: str = "<measured>") -> tuple:
    """Join measurements to poses by image file name.

    Parameters
    ----------
    results : list of (str, Measurement)
        As :func:`measure_images` returns them.
    poses : dict
        ``{image name: (group, q [deg], length [mm])}`` as read from the poses CSV.
    source : str
        The campaign's name in messages.

    Returns
    -------
    campaign : Campaign
        Only the images measured ``ok`` that have a pose, and only complete
        groups (a distance pair with both rows, a sphere with at least 3).
        Each row carries its image's predicted std (``Campaign.std``: lateral,
        the rms of x and y, and z), which the solve adds to the point sigma.
    missing : list of str
        Images with no pose row.
    dropped : dict
        ``{group: reason}`` of groups left out because images failed.
    """
    kinds, groups, q, xyz, L, lines, missing, std = [], [], [], [], [], [], [], []
    for name, m in results:
        key = Path(name).name
        if key not in poses:
            missing.append(name)
            continue
        if not m.ok:
            continue
        k, g, qq, length, line = poses[key]
        kinds.append(k), groups.append(g), q.append(qq), xyz.append(m.xyz), L.append(length)
        lines.append(line)
        std.append([math.sqrt(0.5 * (m.std_xyz[0] ** 2 + m.std_xyz[1] ** 2)), m.std_xyz[2]])
    kinds, groups = np.array(kinds), np.array(groups)
    dropped = {}
    keep = np.ones(len(kinds), bool)
    for g in dict.fromkeys(groups):
        rows = groups == g
        k = kinds[rows][0]
        if k == "distance" and rows.sum() != 2:
            dropped[g] = f"{rows.sum()} of its 2 images measured"
        elif k == "point" and rows.sum() < MIN_POINT_ROWS:
            dropped[g] = f"only {rows.sum()} images measured (needs {MIN_POINT_ROWS})"
        else:
            continue
        keep &= ~rows
    if not keep.any():
        raise CampaignError("no complete group was measured and matched to a pose", source)
    c = Campaign(kinds[keep], groups[keep], np.array(q)[keep], np.array(xyz)[keep],
                 np.array(L)[keep], np.array(lines)[keep], source,
                 np.array(std, dtype=float).reshape(-1, 2)[keep])
    return c.validate(), missing, dropped


def centring_motion(xyz, standoff: float) -> np.ndarray:
    """The camera-frame translation that puts the sphere on the optical axis at `standoff`.

    Moving the camera by ``t`` (in its own frame, without rotating) changes the
    sphere's camera-frame position from ``xyz`` to ``xyz - t``; with
    ``t = (x, y, z - standoff)`` that is ``(0, 0, standoff)``: the paper's
    centring loop (Sec. 3.3) in one step.

    Parameters
    ----------
    xyz : array_like, shape (3,), [mm]
    standoff : float, [mm]

    Returns
    -------
    t : ndarray, shape (3,), [mm]
    """
    x, y, z = np.asarray(xyz, dtype=float)
    return np.array([x, y, z - float(standoff)])
