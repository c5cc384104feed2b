"""Plausibility checks on a campaign: likely unit mistakes and suspicious but parseable rows.

Nothing here refuses input (the readers do that); these checks name what is
probably wrong so that a poor fit comes with its likely cause, and warn about
rows that would silently distort the result.
"""

from __future__ import annotations

import numpy as np

from .units import RANGES

__all__ = ["likely_unit_mistakes", "campaign_warnings"]

#: Joint angles that all lie within this bound [deg] look like radians.
RADIANS_BOUND = np.pi + 1e-6
#: Camera stand-offs whose median is below this [mm] look like metres.
METRES_STANDOFF = 5.0


def _lines(c, rows, most: int = 5) -> str:
    lines = [str(int(c.line[i])) for i in rows[:most]]
    more = f" and {len(rows) - most} more" if len(rows) > most else ""
    return ", ".join(lines) + more


def likely_unit_mistakes(model, campaign) -> list[str]:
    """Sentences naming the unit mistakes the campaign's numbers suggest (empty if none).

    - every joint angle within +-pi while the model's limits are wider: radians;
    - camera stand-offs (z of point and distance rows) with a median of a few
      units: metres;
    - tracker targets that move within a few units: metres;
    - distance (gauge) or spacing lengths outside what a gauge or a plate can be:
      metres or micrometres.
    """
    out = []
    revolute = ~np.array(model.prismatic, bool)  # a prismatic joint's value is in mm
    q = np.asarray(campaign.q, float)[campaign.pose_rows][:, revolute]
    span = np.max(np.abs(model.limits[revolute]), axis=1)
    moving = np.ptp(q, axis=0) > 0 if q.size else np.zeros(len(span), bool)
    # Angles that all fit inside the joint limits read as radians.
    bound = max(RADIANS_BOUND, float(np.radians(span.max())) + 1e-6)
    if q.size and np.all(np.abs(q) <= bound) and np.any(span[moving] > 2 * bound):
        out.append(f"every joint angle lies within +-{bound:.2f} although the joint limits reach "
                   f"+-{span.max():g} deg: radians? symcal reads joint angles in degrees")
    cam = np.isin(campaign.kind, ("point", "distance"))
    if cam.any():
        z = np.median(campaign.xyz[cam, 2])
        med = np.median(np.abs(campaign.xyz[cam]), axis=0)
        if med[2] < max(med[0], med[1]):
            big = "xy"[int(np.argmax(med[:2]))]
            out.append(f"the largest camera coordinate is {big} (median |{big}| {med[:2].max():.4g}"
                       f" against |z| {med[2]:.4g}), not the stand-off z: columns x, y, z "
                       "swapped? symcal reads x, y as the centring error and z as the stand-off")
        elif 0 < abs(z) < METRES_STANDOFF:
            out.append(f"the camera stand-offs (z) have a median of {z:.4g}: metres? symcal "
                       "reads positions in mm")
    out += _tracker_metres(campaign)
    out += _quaternion_order(model, campaign)
    for kind, quantity in (("distance", "gauge"), ("spacing", "spacing")):
        L = np.asarray(campaign.length, float)[campaign.kind == kind]
        L = L[np.isfinite(L)]
        low, high, what = RANGES[quantity]
        if L.size and not low <= np.median(L) <= high:
            med = float(np.median(L))
            unit = "metres" if med < low else "micrometres"
            out.append(f"the {kind} lengths have a median of {med:.4g}, not {what} in mm "
                       f"({low:g}-{high:g}): {unit}? symcal reads lengths in mm")
    return out


#: Quaternions whose rows' relative rotations miss the arm's by more than this [deg]
#: (median), and match them this many times better read scalar-last: written x, y, z, w.
QUAT_ORDER_DEG, QUAT_ORDER_RATIO = 1.0, 10.0


def _quaternion_order(model, campaign) -> list[str]:
    """tracker_pose quaternions written scalar-last (x, y, z, w: ROS, scipy, Eigen's
    coeffs). The rotation between two rows of one station and target, ``M_i^T M_j``, is the
    flange's ``F_i^T F_j`` seen in the target's frame: ``O^T F_i^T F_j O``, whatever the
    station's frame. So the measured relative rotations (as rotation vectors) are the nominal
    arm's turned by one rotation ``O`` (to the arm's model error, a fraction of a degree), in
    the right order only. (Their angles alone cannot tell: a permutation of a quaternion's
    components keeps the angle between two of them.)"""
    rows = np.flatnonzero(campaign.kind == "tracker_pose")
    if campaign.quat is None or len(rows) < 4:
        return []
    from scipy.spatial.transform import Rotation

    from ..kinematics.chain import Chain

    quat = np.asarray(campaign.quat, float)[rows]
    ok = np.all(np.isfinite(quat), 1) & (np.linalg.norm(quat, axis=1) > 0.5)
    rows, quat = rows[ok], quat[ok]
    if len(rows) < 4:
        return []
    F = Rotation.from_matrix(Chain(model).flange_pose(np.asarray(campaign.q, float)[rows])
                             [:, :3, :3])
    station, target = campaign.station_target(rows)
    groups = {}
    for k, g in enumerate(zip(station, target)):
        groups.setdefault(g, []).append(k)
    pairs = [(a, b) for idx in groups.values() for a, b in zip(idx[:-1], idx[1:])]
    if len(pairs) < 3:
        return []
    i, j = np.array(pairs).T
    arm = (F[i].inv() * F[j]).as_rotvec()

    def miss(R):  # the median misfit [deg] of the relative rotations after the best O
        rel = (R[i].inv() * R[j]).as_rotvec()
        O, _ = Rotation.align_vectors(rel, arm)
        return float(np.degrees(np.median(np.linalg.norm(rel - O.apply(arm), axis=1))))

    first = Rotation.from_quat(np.roll(quat, -1, axis=1))  # qw,qx,qy,qz -> scipy's order
    last = Rotation.from_quat(quat)  # the columns read as x, y, z, w
    given = miss(first)
    # (read scalar-last, and read inverted, fit these rotations alike: the rows cannot tell
    # which of the two mistakes it is, only that it is one of them)
    best = min(miss(last), miss(first.inv()))
    if given > QUAT_ORDER_DEG and best * QUAT_ORDER_RATIO < given:
        return [f"the tracker_pose quaternions look scalar-last (x, y, z, w) or inverted (the "
                f"station's orientation in the target's frame, or conjugated): the rotations "
                f"between rows miss the arm's by {given:.3g} deg (median) read as written, and "
                f"by {best:.3g} deg read either way; symcal reads the columns qw,qx,qy,qz "
                "(scalar first), the target's orientation in the station's frame"]
    return []


def _tracker_metres(campaign) -> list[str]:
    """Tracker rows whose targets, seen from each station, all lie in a box smaller than
    METRES_STANDOFF: a robot carries a target over far more than 5 mm in any campaign, so
    the positions are in metres."""
    rows = np.flatnonzero(np.isin(campaign.kind, ("tracker", "tracker_pose")))
    if not rows.size:
        return []
    xyz, group = np.asarray(campaign.xyz, float)[rows], np.asarray(campaign.group)[rows]
    span = max(float(np.linalg.norm(np.ptp(xyz[group == g], axis=0))) for g in set(group))
    if not 0 < span < METRES_STANDOFF:
        return []
    return [f"the tracker targets move within a box of {span:.3g} (diagonal): metres? symcal "
            "reads positions in mm"]


def campaign_warnings(model, campaign) -> list[str]:
    """Warnings about suspicious but parseable rows.

    - duplicated rows (identical kind, group, joints and measurement): they
      count twice and shrink the standard deviations;
    - joint angles outside the model's limits;
    - a stand-off (z) <= 0 on a camera row: the sphere would be behind the camera.
    """
    out = []
    c = campaign
    vals = np.column_stack([c.q, c.xyz])
    key = np.column_stack([np.nan_to_num(vals, nan=0.0).round(12), np.isnan(vals)])
    seen: dict = {}
    dup = []
    for i in range(c.n_rows):
        k = (str(c.kind[i]), str(c.group[i]), key[i].tobytes())
        if k in seen:
            dup.append(i)
        else:
            seen[k] = i
    if dup:
        out.append(f"{len(dup)} duplicated row(s) (lines {_lines(c, dup)}): a repeated row "
                   "counts twice and makes the standard deviations too small")
    lo, hi = model.limits[:, 0], model.limits[:, 1]
    if c.q.shape[1] == model.n_joints:
        outside = np.flatnonzero(np.any((c.q < lo - 1e-9) | (c.q > hi + 1e-9), axis=1))
        if len(outside):
            i = outside[0]
            j = int(np.flatnonzero((c.q[i] < lo - 1e-9) | (c.q[i] > hi + 1e-9))[0])
            unit = "mm" if model.is_prismatic(j + 1) else "deg"
            out.append(f"{len(outside)} row(s) outside the joint limits (lines {_lines(c, outside)});"
                       f" e.g. line {int(c.line[i])}: q{j + 1} = {float(c.q[i, j]):g} {unit}, limits "
                       f"[{float(lo[j]):g}, {float(hi[j]):g}]")
    cam = np.flatnonzero(np.isin(c.kind, ("point", "distance")) & (c.xyz[:, 2] <= 0))
    if len(cam):
        out.append(f"{len(cam)} camera row(s) with a stand-off z <= 0 (lines {_lines(c, cam)}): "
                   "the sphere would be behind the camera")
    return out
