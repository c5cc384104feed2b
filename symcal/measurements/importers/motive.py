"""OptiTrack Motive's CSV export, with the robot's joint log, into tracker rows.

Motive (OptiTrack's motion-capture software) exports a take as CSV ("Data
Export: CSV", format version 1.2x): a first line of ``key,value`` pairs
(``Format Version``, ``Length Units``, ``Rotation Type``, ...), then five
header lines naming every column's ``Type`` (``Rigid Body``, ``Marker``, ...),
``Name``, ``ID``, what it holds (``Rotation``, ``Position``, ``Mean Marker
Error``) and its axis (``Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,...``), then one
line per frame. A rotation is a quaternion ``X, Y, Z, W`` (scalar last); an
occluded body leaves its fields empty.

A robot calibration records the arm standing still at each pose. The joint
log (a documented plain CSV) gives every pose its time window in the take's
clock: ``time_start,time_end,q1,...,qn`` [s, deg, prismatic joints mm]. Each
pose becomes one row per tracked object seen in enough of its frames: a rigid
body a ``tracker_pose`` row (mean position, chordal mean orientation), a marker
a ``tracker`` row; ``group`` is ``STATION/NAME``.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import CampaignError
from ..campaign import TRACKER_SEP, Campaign, validate_structure
from ..campaign_csv import csv_rows, csv_table
from ..tracker import quaternion_from_rotation, rotation_from_quaternion

__all__ = ["read_motive_csv", "campaign_from_motive", "UNITS_MM"]

#: Motive's ``Length Units`` -> mm.
UNITS_MM = {"millimeters": 1.0, "centimeters": 10.0, "meters": 1000.0}
#: Column types that become rows.
_TYPES = {"Rigid Body": "tracker_pose", "Marker": "tracker"}


def _float(text, file, line, col):
    s = text.strip()
    if not s:
        return math.nan
    try:
        return float(s)
    except ValueError:
        raise CampaignError(f"{s!r} is not a number", file, line, col) from None


def read_motive_csv(path, units: str | None = None) -> dict:
    """A Motive take: ``{"header", "time" (n_frames,) [s], "objects"}``.

    ``objects`` maps each rigid body or marker name to ``{"kind", "position" (n, 3)
    [mm], "quaternion" (n, 4) (qw, qx, qy, qz) or None}``, NaN where occluded.
    `units` (``millimeters``, ``centimeters``, ``meters``) overrides the header's
    ``Length Units``.
    """
    file = str(path)
    rows = csv_rows(path)
    if len(rows) < 6:
        raise CampaignError("not a Motive CSV export: fewer than 6 non-empty lines", file)
    line0, first = rows[0]
    header = {first[i].strip(): first[i + 1].strip() for i in range(0, len(first) - 1, 2)}
    if "Format Version" not in header:
        raise CampaignError("not a Motive CSV export: the first line has no 'Format Version'",
                            file, line0, 1)
    unit = (units or header.get("Length Units", "")).lower()
    if unit not in UNITS_MM:
        raise CampaignError(f"length units {unit or '(none)'!r}: expected one of "
                            f"{', '.join(UNITS_MM)} (export with Motive's 'Units' option, or give "
                            "--units)", file, line0)
    lines = [f for _, f in rows[1:6]]
    tags = [f[1].strip() if len(f) > 1 else "" for f in lines[:3]] + [lines[4][0].strip()]
    if tags != ["Type", "Name", "ID", "Frame"]:
        raise CampaignError("not a Motive CSV export: expected the Type, Name, ID, "
                            "Rotation/Position and Frame,Time lines", file, rows[1][0])
    return _columns(header, lines, rows[6:], UNITS_MM[unit], file)


def _columns(header, lines, data, scale, file) -> dict:
    types, names, _, what, axis = (list(f) + [""] * (len(lines[4]) - len(f)) for f in lines)
    cols: dict = {}
    for j in range(2, len(axis)):
        kind = _TYPES.get(types[j].strip())
        if kind is None or what[j].strip() not in ("Rotation", "Position"):
            continue
        name = names[j].strip().replace(TRACKER_SEP, "_")
        cols.setdefault(name, {"kind": kind})[f"{what[j].strip()}{axis[j].strip()}"] = j
    if any(o["kind"] == "tracker_pose" for o in cols.values()) and \
            header.get("Rotation Type", "Quaternion").lower() != "quaternion":
        raise CampaignError(f"rotation type {header['Rotation Type']!r}: export rigid bodies "
                            "with Motive's rotation type 'Quaternion'", file, 1)
    values = np.array([[_float(f[j], file, ln, j + 1) if j < len(f) else math.nan
                        for j in range(len(axis))] for ln, f in data]).reshape(-1, len(axis))
    objects = {}
    for name, c in cols.items():
        need = ["PositionX", "PositionY", "PositionZ"]
        if any(k not in c for k in need):
            continue
        entry = {"kind": c["kind"], "position": values[:, [c[k] for k in need]] * scale,
                 "quaternion": None}
        if c["kind"] == "tracker_pose":
            qk = ["RotationW", "RotationX", "RotationY", "RotationZ"]
            if any(k not in c for k in qk):
                raise CampaignError(f"rigid body {name!r} has no quaternion X,Y,Z,W columns",
                                    file, 1)
            entry["quaternion"] = values[:, [c[k] for k in qk]]
        objects[name] = entry
    if not objects:
        raise CampaignError("no rigid body or marker with X,Y,Z position columns", file)
    return {"header": header, "time": values[:, 1], "objects": objects}


def _mean_pose(pos, quat):
    """The mean position and the chordal mean orientation (as a unit quaternion)."""
    p = pos.mean(axis=0)
    if quat is None:
        return p, [math.nan] * 4
    R = rotation_from_quaternion(quat)
    U, _, Vt = np.linalg.svd(R.sum(axis=0))
    M = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0]) @ Vt
    return p, quaternion_from_rotation(M).tolist()


def campaign_from_motive(takes, poses, stations=None, units=None, min_frames: int = 5,
                         position_only: bool = False, n_joints: int | None = None):
    """Tracker rows of Motive takes (one per station) and their joint logs.

    Parameters
    ----------
    takes, poses : list of str or Path
        A Motive CSV and its joint log (``time_start,time_end,q1..qn``) per station.
    stations : list of str, optional
        Station names (default ``S1, S2, ...``).
    min_frames : int
        A pose needs an object in at least this many frames of its window.
    position_only : bool
        Rigid bodies as position targets (``tracker`` rows) too.

    Returns
    -------
    campaign : Campaign
    comments : list of str
    """
    stations = stations or [f"S{k + 1}" for k in range(len(takes))]
    rows = {"kind": [], "group": [], "q": [], "xyz": [], "quat": [], "line": []}
    comments = []
    for take, log, st in zip(takes, poses, stations):
        t = read_motive_csv(take, units)
        q, windows, lines = _joint_log(log, n_joints)
        skipped, spreads = 0, []
        for qi, (a, b), ln in zip(q, windows, lines):
            sel = (t["time"] >= a) & (t["time"] <= b)
            for name, o in t["objects"].items():
                ok = sel & np.all(np.isfinite(o["position"]), axis=1)
                if o["quaternion"] is not None:
                    ok &= np.all(np.isfinite(o["quaternion"]), axis=1)
                if ok.sum() < min_frames:
                    skipped += 1
                    continue
                quat = None if position_only or o["quaternion"] is None else o["quaternion"][ok]
                p, qq = _mean_pose(o["position"][ok], quat)
                spreads.append((float(np.sqrt(np.mean(np.sum((o["position"][ok] - p) ** 2, 1)))),
                                ln, name))
                rows["kind"].append("tracker" if quat is None else "tracker_pose")
                for k, v in (("group", f"{st}{TRACKER_SEP}{name}"), ("q", qi), ("xyz", p),
                             ("quat", qq), ("line", ln)):
                    rows[k].append(v)
        moved = _moving_windows(spreads)
        if moved:
            s, ln, name = moved[0]
            more = f" (and {len(moved) - 1} more)" if len(moved) > 1 else ""
            raise CampaignError(
                f"{name}: its positions in this pose's window spread by {s:.3g} mm RMS "
                f"(the take's median window: "
                f"{np.median([v for v, _, _ in spreads]):.3g} mm){more}: the robot moved "
                "within the window (a window that reaches into the next pose, or times of "
                "another clock?)", str(log), ln)
        comments.append(f"station {st}: Motive take {take} ({t['header'].get('Take Name', '')}),"
                        f" joint log {log}: {len(q)} poses, {skipped} (pose, object) pairs seen "
                        f"in fewer than {min_frames} frames left out")
    if not rows["kind"]:
        raise CampaignError("no pose saw any object in enough frames", str(takes[0]))
    quat = np.array(rows["quat"], float)
    c = Campaign(np.array(rows["kind"]), np.array(rows["group"]), np.array(rows["q"], float),
                 np.array(rows["xyz"], float), np.full(len(rows["kind"]), np.nan),
                 np.array(rows["line"]), str(takes[0]),
                 None, quat if np.isfinite(quat).any() else None)
    validate_structure(c, n_joints)
    return c, comments


#: A pose's window whose positions spread (RMS about their mean) by more than MOVED_MM, or
#: by more than MOVING_RATIO times the take's median window and MOVING_MM: the robot moved
#: in it. A robot at rest gives the camera system's own noise (a few tenths of a mm at
#: most) in every window, alike; frames from two poses spread by the distance between them
#: (tens to hundreds of mm), in one window or, when every window is too wide, in all.
MOVED_MM, MOVING_RATIO, MOVING_MM = 5.0, 20.0, 1.0


def _moving_windows(spreads) -> list:
    """The (spread [mm], line, object) of windows where the robot moved, worst first."""
    if not spreads:
        return []
    med = float(np.median([s for s, _, _ in spreads]))
    return sorted((x for x in spreads if x[0] > MOVED_MM
                   or (len(spreads) >= 3 and x[0] > MOVING_RATIO * med and x[0] > MOVING_MM)),
                  key=lambda x: -x[0])


def _joint_log(path, n_joints):
    """``(q (m, n), windows (m, 2) [s], lines)`` of a joint log."""
    file = str(path)
    line0, header, data = csv_table(path, "a joint log (time_start,time_end,q1,...)")
    nq = len(header) - 2
    want = ["time_start", "time_end"] + [f"q{i}" for i in range(1, nq + 1)]
    if nq < 1 or header != want:
        raise CampaignError(f"a joint log's header is {','.join(want[:3])},...; got "
                            f"{','.join(header[:3])!r}", file, line0, 1)
    if n_joints is not None and nq != n_joints:
        raise CampaignError(f"{nq} joint columns but the model has {n_joints} joints", file,
                            line0)
    vals, lines = [], []
    for ln, f in data:
        if len(f) != len(header):
            raise CampaignError(f"{len(f)} fields, the header has {len(header)}", file, ln)
        v = [_float(x, file, ln, j + 1) for j, x in enumerate(f)]
        if not all(map(math.isfinite, v)) or not v[0] <= v[1]:
            raise CampaignError("every field is a number and time_start <= time_end", file, ln)
        vals.append(v)
        lines.append(ln)
    if not vals:
        raise CampaignError("no poses: the joint log has a header only", file, line0)
    vals = np.array(vals)
    return vals[:, 2:], vals[:, :2], lines
