"""A pose file a robot can run: the plan's joint targets in order, with an approach pose
before each group, a joint-limit check and the image each pose should show.

One row per target, in the order the controller visits them (the plan's
collision-free order, :mod:`symcal.planning.order`). Before the first view of
each sphere (and of each gauge pair) comes an **approach** pose: the same
camera orientation, backed off along the optical axis by ``approach`` mm (half
or a quarter of it where that is out of reach or within the margin of a
limit), in the IK branch nearest that view, so the arm comes in along the
line of sight.

Columns of the CSV (the JSON has the same rows under ``poses``):

``step``
    1, 2, ... in execution order.
``role``
    ``approach`` (move only, take no image) or ``measure`` (take the image;
    its campaign row is ``row``).
``kind, group``
    The campaign row's kind and group (the sphere or the gauge pair).
``row``
    The 1-based row of the plan CSV this image belongs to (empty for approaches).
``q1 .. qn``
    Joint targets [deg].
``u, v, radius_px``
    Where the sphere's image should be: its centre [px] and apparent radius
    [px] (``f R / sqrt(h^2 - R^2)``), from the model, the camera file and the
    sphere's diameter: a sphere far from there says the cell does not match.
``standoff_mm``
    The distance from the camera to the sphere centre.
``limit_margin_deg``
    The smallest distance of any joint from its limit; below the margin the
    row is flagged (``within_margin`` false).

Beside it, ``<name>_images.csv`` is the poses file of ``symcal measure
--poses``: the image taken at step ``k`` is ``stepKKK.png`` (``step007.png``).
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np

from .._io import atomic_write

__all__ = ["pose_file_rows", "write_pose_files", "expected_image", "pose_files_for_plan"]


def expected_image(camera, xyz, diameter: float):
    """Centre [px] and radius [px] of a sphere at camera-frame `xyz` (m, 3) [mm]."""
    from ..vision.render import distort_normalized

    xyz = np.atleast_2d(xyz)
    xd, yd = distort_normalized(xyz[:, 0] / xyz[:, 2], xyz[:, 1] / xyz[:, 2], camera.dist)
    K = camera.K
    u = K[0, 0] * xd + K[0, 1] * yd + K[0, 2]
    v = K[1, 1] * yd + K[1, 2]
    R = 0.5 * diameter
    h = np.linalg.norm(xyz, axis=1)
    return u, v, camera.f * R / np.sqrt(np.maximum(h * h - R * R, 1e-9))


def _approach(ik, chain, q, back: float):
    """Joints of the camera at `q` backed off by `back` mm along its axis (nearest branch),
    or None when no branch reaches it."""
    T = chain.tool_pose(q[None])[0]
    T[:3, 3] -= back * T[:3, 2]
    res = ik.solve(T[None], q_ref_deg=q)
    ok = np.nonzero(res.ok[0])[0]
    if not len(ok):
        return None
    cand = res.q[0, ok]
    return cand[np.argmin(np.max(np.abs(cand - q), axis=1))]


def pose_file_rows(model, campaign, camera, diameter: float, approach: float = 100.0,
                   margin: float = 5.0) -> tuple:
    """The rows of the pose file (see the module) and a summary.

    Parameters
    ----------
    model : RobotModel
        The model the plan was made with (its tool: the camera mount).
    campaign : Campaign
        The plan's rows in execution order (``x, y, z``: where a centred camera
        sees the sphere).
    camera : Camera
    diameter : float, [mm]
    approach : float, [mm]
        Back-off of the approach poses (0: none).
    margin : float, [deg]

    Returns
    -------
    rows : list of dict
    summary : dict
        ``{"targets", "approaches", "below_margin", "missing_approach", "margin_deg"}``.
    """
    from ..kinematics.chain import Chain
    from ..kinematics.numik import ik_for

    chain = Chain(model)
    ik = ik_for(chain)
    lo, hi = model.limits[:, 0], model.limits[:, 1]
    u, v, rad = expected_image(camera, campaign.xyz, diameter)
    rows, seen, missing = [], set(), []
    n = model.n_joints

    def add(role, i, q, uvr, h):
        m = float(np.min(np.minimum(q - lo, hi - q)))
        rows.append({"step": len(rows) + 1, "role": role, "kind": str(campaign.kind[i]),
                     "group": str(campaign.group[i]), "row": i + 1 if role == "measure" else None,
                     **{f"q{k + 1}": float(q[k]) for k in range(n)},
                     "u": float(uvr[0]), "v": float(uvr[1]), "radius_px": float(uvr[2]),
                     "standoff_mm": float(h), "limit_margin_deg": m, "within_margin": m >= margin})

    for i in range(campaign.n_rows):
        q, g = np.asarray(campaign.q[i], float), str(campaign.group[i])
        if approach > 0 and g not in seen:
            seen.add(g)
            for back in (approach, approach / 2, approach / 4):  # nearer where out of reach
                qa = _approach(ik, chain, q, back)
                if qa is not None and np.all(qa >= lo + margin) and np.all(qa <= hi - margin):
                    break
            if qa is None:
                missing.append(g)
            else:
                xyz = campaign.xyz[i] + [0.0, 0.0, back]
                ua, va, ra = expected_image(camera, xyz, diameter)
                add("approach", i, qa, (ua[0], va[0], ra[0]), np.linalg.norm(xyz))
        add("measure", i, q, (u[i], v[i], rad[i]), np.linalg.norm(campaign.xyz[i]))
    below = [r["step"] for r in rows if not r["within_margin"]]
    return rows, {"targets": len(rows), "approaches": sum(r["role"] == "approach" for r in rows),
                  "below_margin": below, "missing_approach": missing, "margin_deg": margin,
                  "approach_mm": approach}


def write_pose_files(rows, summary, csv_path, json_path, meta: dict) -> None:
    """The CSV (atomic) and its JSON twin (``summary``, ``meta`` and ``poses``)."""
    keys = list(rows[0])
    with atomic_write(csv_path, newline="") as fh:
        fh.write("# symcal pose file: run the rows in order; 'approach' rows move only\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(keys)
        for r in rows:
            w.writerow(["" if r[k] is None else (f"{r[k]:.6f}" if isinstance(r[k], float)
                                                 else str(r[k]).lower() if isinstance(r[k], bool)
                                                 else r[k]) for k in keys])
    with atomic_write(json_path) as fh:
        json.dump({**meta, **summary, "poses": rows}, fh, indent=1,
                  default=lambda o: None if isinstance(o, float) and math.isnan(o) else str(o))
        fh.write("\n")


def _write_image_poses(rows, campaign, path, n):
    """``measure --poses``'s file: the image of step k is ``stepKKK.png``."""
    with atomic_write(path, newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["image", "kind", "group", *[f"q{k + 1}" for k in range(n)], "length"])
        for r in rows:
            if r["role"] != "measure":
                continue
            L = campaign.length[r["row"] - 1]
            w.writerow([f"step{r['step']:03d}.png", r["kind"], r["group"],
                        *[f"{r[f'q{k + 1}']:.6f}" for k in range(n)],
                        "" if not np.isfinite(L) else f"{L:.6f}"])


def pose_files_for_plan(model, campaign, camera_file, diameter, approach, margin, csv_path,
                        meta: dict) -> str:
    """``plan --poses-out``: check the options, write the CSV and its ``.json`` twin and
    say what was written (one line, with the rows below the margin)."""
    from pathlib import Path

    from ..errors import InputError
    from ..vision.camera import camera_from_file

    if camera_file is None or diameter is None:
        raise InputError("--poses-out needs --camera CAM.yaml and --diameter MM (the image "
                         "each pose should show)")
    if Path(csv_path).suffix.lower() == ".json":
        raise InputError(f"--poses-out {csv_path}: give the CSV's name; its .json twin is "
                         "written beside it")
    if not diameter > 0 or not approach >= 0 or not margin >= 0:
        raise InputError("--diameter must be positive, --approach and --margin not negative")
    rows, summary = pose_file_rows(model, campaign, camera_from_file(camera_file), diameter,
                                   approach, margin)
    json_path = Path(csv_path).with_suffix(".json")
    images_path = Path(csv_path).with_name(Path(csv_path).stem + "_images.csv")
    write_pose_files(rows, summary, csv_path, json_path, meta)
    _write_image_poses(rows, campaign, images_path, model.n_joints)
    text = (f"wrote {csv_path}, {json_path} and {images_path} (for measure --poses): "
            f"{summary['targets']} targets ({summary['approaches']} approaches)")
    if summary["below_margin"]:
        text += (f"; {len(summary['below_margin'])} within {margin:g} deg of a joint limit "
                 f"(steps {', '.join(map(str, summary['below_margin'][:8]))})")
    if summary["missing_approach"]:
        text += f"; no approach pose reachable for {', '.join(summary['missing_approach'])}"
    return text
