"""Files of the hand-eye step: the joints of the views, the result JSON, the model's tool.

**Joints file** (CSV): a header ``image,q1,...,qn`` (other columns, such as
``kind,length`` of a poses file, are ignored), one row per image with the
joint angles [deg] it was taken at. Images are matched by file name. For
``symcal locate`` it also has a ``group`` column: the sphere each image shows.

**Result JSON** (``symcal camera handeye --out``): ``verdict`` and ``reason``
first, then ``mount`` (the camera frame in the flange frame: ``matrix``
4x4 [mm], ``xyz`` [mm], ``rpy`` [deg] (URDF roll-pitch-yaw), their ``std``),
``tool`` (the model's values that hold the mount: the last link's ``a`` and
``theta d a alpha beta`` of the ``[tool]`` table [mm, deg], their ``std`` and
``along``: where the optical centre lies on the optical axis from the tool
origin [mm], 0 but where :func:`symcal.kinematics.frames.mount_in_model` says), ``board`` (its frame in
the base frame), the reprojection figures, the views' spread and condition
and every OpenCV method against the refined mount; with ``--focal-std``,
``focal`` (the refined ``fx, fy`` [px], their std and the change from the
camera file). The mount's std holds the arm's uncertainty (the result's
covariance, ``--result``).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..errors import CampaignError, InputError

__all__ = ["read_joints", "views_from_images", "mount_tool", "model_with_mount",
           "handeye_to_dict", "write_handeye_json", "read_handeye_json"]


def read_joints(path, n_joints: int, groups: bool = False) -> dict:
    """``{image file name: q (n_joints,) [deg]}`` from a joints CSV (see the module).

    With `groups`, the file needs a ``group`` column too (the sphere an image
    shows, as in a poses file) and the values are ``(q, group)``.
    """
    from ..measurements.campaign_csv import csv_table

    path = Path(path)
    line0, header, rows = csv_table(path, "a joints file (image,q1..qn)")
    want = [f"q{i}" for i in range(1, n_joints + 1)]
    cols = [h.strip().lower() for h in header]
    need = (["group"] if groups else []) + want
    if not cols or cols[0] != "image" or any(w not in cols for w in need):
        raise CampaignError(f"expected the header image,{','.join(need)} (the model has "
                            f"{n_joints} joints)", str(path), line0, 1)
    idx = [cols.index(w) for w in want]
    out = {}
    for line, fields in rows:
        if len(fields) != len(cols):
            raise CampaignError(f"expected {len(cols)} fields, got {len(fields)}", str(path), line,
                                min(len(fields), len(cols)) + 1)
        q = []
        for k in idx:
            try:
                v = float(fields[k])
            except ValueError:
                raise CampaignError(f"{cols[k]}: {fields[k]!r} is not a number", str(path), line,
                                    k + 1) from None
            if not math.isfinite(v):
                raise CampaignError(f"{cols[k]}: not finite", str(path), line, k + 1)
            q.append(v)
        name = Path(fields[0].strip()).name
        if name in out:
            raise CampaignError(f"image {name} is listed twice", str(path), line, 1)
        if groups:
            g = fields[cols.index("group")].strip()
            if not g:
                raise CampaignError("empty group (the sphere's name)", str(path), line,
                                    cols.index("group") + 1)
            out[name] = (np.array(q), g)
        else:
            out[name] = np.array(q)
    if not out:
        raise CampaignError("no rows", str(path))
    return out


def views_from_images(paths, joints: dict, board, camera, source="joints file"):
    """Board views of the images that show the board and have joints.

    Returns
    -------
    views : list of BoardView
    failed : list of str
        ``"image: why"`` of images left out.
    """
    from .handeye import BoardView
    from .measure import _read

    views, failed = [], []
    for p in paths:
        name = Path(p).name
        if name not in joints:
            failed.append(f"{p}: no row in the {source}")
            continue
        img = _read(p)
        if isinstance(img, str):
            failed.append(f"{p}: {img}")
            continue
        if (img.shape[1], img.shape[0]) != (camera.width, camera.height):
            raise InputError(f"{p}: {img.shape[1]}x{img.shape[0]} px, but the camera file is "
                             f"{camera.width}x{camera.height} px")
        found = board.find(img)
        if isinstance(found, str):
            failed.append(f"{p}: {found}")
            continue
        obj, ip = found
        views.append(BoardView(str(p), joints[name], np.asarray(obj, float).reshape(-1, 3),
                               np.asarray(ip, float).reshape(-1, 2)))
    return views, failed


def mount_tool(result, model) -> tuple:
    """The mount as the model's parameters, their std and ``along``.

    Returns
    -------
    values, std : dict
        ``{name: value}`` [mm, deg] of the last link's ``a`` and the ``[tool]``
        row (:func:`symcal.kinematics.frames.mount_in_model`), and their std,
        propagated from the mount's covariance.
    along : float, [mm]
    """
    from ..kinematics.frames import mount_in_model
    from .handeye import _apply

    values, along = mount_in_model(model, result.X)
    names = list(values)
    J = np.zeros((len(names), 6))
    h = np.r_[[1e-6] * 3, [1e-4] * 3]
    for k in range(6):
        d = np.zeros(12)
        d[k] = h[k]
        vp = mount_in_model(model, _apply(result.X, np.eye(4), d)[0])[0]
        d[k] = -h[k]
        vm = mount_in_model(model, _apply(result.X, np.eye(4), d)[0])[0]
        J[:, k] = [(vp[n] - vm[n]) / (2 * h[k]) for n in names]
    sd = np.sqrt(np.clip(np.diag(J @ result.cov[:6, :6] @ J.T), 0, None))
    return values, dict(zip(names, map(float, sd))), along


#: Deviation bound [mm] of the mount's offsets in the model: a mount found on the nominal
#: arm is off by the arm's errors (several mm at the board's distance), and a bracket is
#: the least known part of a cell (as ``urdf import`` bounds a tool's offsets).
MOUNT_BOUND_MM = 25.0
#: Deviation bound [deg] of the mount's tilt: on the nominal arm, weakly spread views
#: amplify the arm's orientation errors (0.5 deg for Table 2) several times.
MOUNT_BOUND_DEG = 10.0


def model_with_mount(model, values: dict, name: str | None = None, free_roll: bool = False,
                     prior: dict | None = None):
    """A copy of `model` with the mount's `values` as nominal values.

    A model in the paper's form identifies the tool's ``theta`` (the camera's
    roll, tied there to the direction of its offset). With the last link's
    ``a`` holding the rest of the mount, the roll is free of the offset: it is
    what the hand-eye step measures best (its std is a few millidegrees) and
    what centred views of a sphere do not see (a roll about the optical axis
    leaves a centred sphere where it is). So ``theta<n+1>`` is fixed at the
    hand-eye value and ``a<n>`` identified in its place: with the tool's ``a``,
    ``alpha`` and ``beta`` these hold the optical axis (the four parameters a
    point constraint sees). With `free_roll` (a mount found on the nominal arm,
    verdict ``arm errors``, whose roll can be degrees off) the model stays in
    the paper's form instead: ``theta<n+1>`` identified, ``a<n>`` fixed. Their
    offsets and tilts get the bounds :data:`MOUNT_BOUND_MM` and
    :data:`MOUNT_BOUND_DEG`.

    With `prior` (``{name: sd}`` [mm, deg], the hand-eye's std with the arm's
    uncertainty in it, :func:`mount_tool`), the mount's parameters the campaign
    sees weakly or not at all (the roll ``theta<n+1>``, ``d<n+1>`` along the
    axis) are identified too, held by that Gaussian prior about the hand-eye
    value instead of fixed at it: their uncertainty then reaches every
    parameter's std (``prior_measured``: the evidence holds them at that std).
    """
    model = model.with_deviations({k: v - model.value(k) for k, v in values.items()},
                                  name=name or model.name)
    n = model.n_joints
    ident = list(model.identified)
    if model.tool_kind == "frame" and free_roll:
        ident = [p for p in ident if p != f"a{n}"] + [f"theta{n + 1}"]
        model = model.with_identified(ident)
    elif model.tool_kind == "frame" and f"a{n}" not in ident and f"theta{n + 1}" in ident:
        ident = [p for p in ident if p != f"theta{n + 1}"] + [f"a{n}"]
        model = model.with_identified(ident)
    if prior:
        extra = [k for k in prior if k not in model.identified]
        model = replace(model.with_identified(list(model.identified) + extra),
                        prior={**model.prior, **{k: float(v) for k, v in prior.items()}},
                        prior_measured=tuple(dict.fromkeys((*model.prior_measured, *prior))))
    model = replace(model, bound_overrides={k: v for k, v in model.bound_overrides.items()
                                            if k in model.identified})
    wide = {p: (-MOUNT_BOUND_MM, MOUNT_BOUND_MM) for p in (f"a{n}", f"a{n + 1}", f"d{n + 1}")
            if p in model.identified and p not in model.bound_overrides}
    wide.update({p: (-MOUNT_BOUND_DEG, MOUNT_BOUND_DEG) for p in (f"theta{n + 1}", f"alpha{n + 1}",
                                                              f"beta{n + 1}")
                 if p in model.identified and p not in model.bound_overrides})
    return model.with_bounds(wide) if wide else model


def _frame_dict(T, std6=None) -> dict:
    from ..kinematics.frames import rpy_from_rotation

    out = {"matrix": np.round(T, 12).tolist(), "xyz": T[:3, 3].tolist(),
           "rpy": np.degrees(rpy_from_rotation(T[:3, :3])).tolist()}
    if std6 is not None:
        out["std"] = std6
    return out


def handeye_to_dict(result, model, nominal_tool=None) -> dict:
    """The result JSON's content (see the module)."""
    tool, std, along = mount_tool(result, model)
    out = {"verdict": result.verdict, "reason": result.reason,
           "mount": _frame_dict(result.X, {k: result.std[k] for k in
                                           ("x", "y", "z", "rx", "ry", "rz")}),
           "tool": {**tool, "std": std, "along_mm": along},
           "board": _frame_dict(result.Y, {k[6:]: v for k, v in result.std.items()
                                           if k.startswith("board_")}),
           "rms_px": result.rms_px, "sigma_px": result.sigma_px, "views": len(result.per_view_rms_px),
           "corners": result.n_corners, "per_view_rms_px": result.per_view_rms_px,
           "spread_deg": result.spread_deg.tolist(), "condition": result.condition,
           "start": result.start, "methods": result.methods, "model": model.name,
           "mount_covariance": {"order": ["rx", "ry", "rz", "x", "y", "z"],
                                "units": "rad, mm (flange frame)",
                                "matrix": result.cov[:6, :6].tolist()}}
    if result.camera is not None and "fx" in result.std:
        K0, K = np.asarray(result.extra.get("camera_in", result.camera.K)), result.camera.K
        out["focal"] = {"fx": float(K[0, 0]), "fy": float(K[1, 1]),
                        "fx_std": result.std["fx"], "fy_std": result.std["fy"],
                        "fx_change": float(K[0, 0] - K0[0, 0]),
                        "fy_change": float(K[1, 1] - K0[1, 1])}
    if nominal_tool is not None:
        from .handeye import _difference

        ang, dist = _difference(nominal_tool, result.X)
        out["from_nominal"] = {"rotation_deg": ang, "translation_mm": dist}
    return out


def write_handeye_json(data: dict, path) -> None:
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=1)
        fh.write("\n")


def read_handeye_json(path) -> dict:
    """The mount of a hand-eye result JSON: ``{"X": (4, 4), "std": {...}, "cov": (6, 6),
    "verdict": str, "data": the whole JSON}``."""
    from .._io import read_json

    data = read_json(path, "a symcal camera handeye result")
    try:
        X = np.array(data["mount"]["matrix"], float).reshape(4, 4)
        std = {k: float(v) for k, v in data["mount"]["std"].items()}
        cov = np.array(data["mount_covariance"]["matrix"], float).reshape(6, 6)
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{path}: not a hand-eye result (no mount.matrix, mount.std "
                         "and mount_covariance)") from None
    if not np.all(np.isfinite(X)) or not np.allclose(X[:3, :3] @ X[:3, :3].T, np.eye(3),
                                                      atol=1e-6):
        raise InputError(f"{path}: mount.matrix is not a rigid transform")
    return {"X": X, "std": std, "cov": cov, "verdict": str(data.get("verdict", "")), "data": data}
