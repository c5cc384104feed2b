"""The paper's verification protocols on a real robot: a program to execute, and its readings.

``write_plan`` writes the gauge moves and the configuration test as joint
targets, for the nominal and the calibrated model, in one CSV that a user
executes on the robot. ``statistics_from_measured`` reads the same file back
with what the dial gauge (the moved distance of each gauge move, on its
``end`` row) and the camera or probe (the tool position of each
configuration row, in any fixed frame) showed, and computes the figures of
``symcal verify`` (Figs. 13 and 14), nominal against calibrated.
"""

from __future__ import annotations

import csv
import math

import numpy as np

from .._io import atomic_write
from ..errors import CampaignError
from .iso9283 import configuration_figures, gauge_figures
from .verify import (configuration_statistics, gauge_statistics, plan_configurations,
                     plan_gauge_moves)

__all__ = ["write_plan", "statistics_from_measured", "PLAN_MEASURED"]

PLAN_MEASURED = ["measured_length", "measured_x", "measured_y", "measured_z"]


def _rpy(R):
    from ..kinematics.frames import rpy_from_rotation
    return np.degrees(rpy_from_rotation(R))


def write_plan(path, model, params: dict, settings=None, ik=None, comments=(),
               cycles: int = 1) -> dict:
    """Write the program; `params` is ``{"nominal": p, "calibrated": p}`` [mm, deg].

    With ``cycles > 1`` every gauge move (start, end) and every configuration
    row is repeated that many times, cycle by cycle (ISO 9283's protocol: the
    repeats give the repeatabilities RD and RP, see :mod:`symcal.use.iso9283`).

    Returns the number of moves and poses per model.
    """
    if int(cycles) < 1:
        raise CampaignError(f"--cycles {cycles}: must be 1 or more")
    n = model.n_joints
    header = ["protocol", "model", "id", "cycle", "point", *[f"q{i}" for i in range(1, n + 1)],
              "x", "y", "z", "rx", "ry", "rz", "length", *PLAN_MEASURED]
    counts = {}
    rows = []
    for label, p in params.items():
        g = plan_gauge_moves(model, p, settings, ik)
        poses = plan_configurations(model, p, settings, ik)
        for c in range(1, int(cycles) + 1):
            for k in range(len(g["lengths_mm"])):
                for point, T, q in (("start", g["Ta"][k], g["qa"][k]),
                                    ("end", g["Tb"][k], g["qb"][k])):
                    rows.append(["gauge", label, k + 1, c, point, *q, *T[:3, 3],
                                 *_rpy(T[:3, :3]), g["lengths_mm"][k], "", "", "", ""])
            for k, pose in enumerate(poses):
                T = pose["T"]
                for b, q in zip(pose["branches"], pose["q"]):
                    rows.append(["configuration", label, k + 1, c, b, *q, *T[:3, 3],
                                 *_rpy(T[:3, :3]), "", "", "", "", ""])
        counts[label] = {"moves": int(len(g["lengths_mm"])), "poses": len(poses),
                         "cycles": int(cycles)}
    with atomic_write(path, newline="") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        fh.write("# execute every row's joints; fill measured_length on each gauge 'end' row "
                 "(the moved distance, mm) and measured_x,y,z on each configuration row (the "
                 "tool position in any fixed frame, mm; in the robot's base frame for ISO 9283's "
                 "pose accuracy AP, with --base-frame)\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for r in rows:
            w.writerow([v if isinstance(v, str) else repr(float(v)) if not isinstance(v, int)
                        else v for v in r])
    return counts


def statistics_from_measured(path, base_frame: bool = False) -> dict:
    """``{model: {"gauge": ..., "configuration": ...}}`` from a filled-in plan.

    Each entry also carries ``iso9283``: AD and RD per gauge move, vAP and RP
    per pose (the IK branches are the approach paths, the ``cycle`` column the
    repeats) and, with `base_frame` (the readings are in the robot's base
    frame, where the plan's x, y, z are), the pose accuracy AP.

    Raises
    ------
    CampaignError
        Naming the file, line and column of a missing or malformed reading.
    """
    from ..measurements.campaign import _show
    from ..measurements.campaign_csv import csv_table

    file = str(path)
    line0, header, body = csv_table(path, "a symcal verify plan")
    need = ["protocol", "model", "id", "point", "length", *PLAN_MEASURED]
    if base_frame:
        need += ["x", "y", "z"]
    for col in need:
        if col not in header:
            raise CampaignError(f"missing column {col!r}: not a symcal verify plan", file, line0)
    at = {c: header.index(c) for c in need}
    if "cycle" in header:  # plans before ISO 9283's cycles had none: one cycle
        at["cycle"] = header.index("cycle")

    def number(fields, col, line):
        text = fields[at[col]].strip() if at[col] < len(fields) else ""
        if not text:
            raise CampaignError(f"{col} is empty: fill in the reading", file, line, at[col] + 1)
        try:
            v = float(text)
        except ValueError:
            raise CampaignError(f"{col}: {_show(text)} is not a number", file, line,
                                at[col] + 1) from None
        if not math.isfinite(v):
            raise CampaignError(f"{col}: {_show(text)} is not finite", file, line, at[col] + 1)
        return v

    gauge, conf, target, commanded = {}, {}, {}, {}
    xyz_at = [header.index(c) for c in "xyz"] if set("xyz") <= set(header) else None
    for line, f in body:
        if len(f) != len(header):
            raise CampaignError(f"{len(f)} fields, the header has {len(header)}", file, line,
                                min(len(f), len(header)) + 1)
        proto, model, key, point = (f[at[c]].strip() for c in ("protocol", "model", "id", "point"))
        if proto == "gauge":
            if point == "end":
                gauge.setdefault(model, {}).setdefault(key, []).append(
                    (number(f, "length", line), number(f, "measured_length", line)))
        elif proto == "configuration":
            P = [number(f, c, line) for c in ("measured_x", "measured_y", "measured_z")]
            conf.setdefault(model, {}).setdefault(key, {}).setdefault(point, []).append(P)
            if xyz_at is not None:
                try:
                    commanded.setdefault(model, {})[key] = [float(f[c]) for c in xyz_at]
                except ValueError:
                    pass  # the plan's own columns; only --base-frame needs them
            if base_frame:
                target.setdefault(model, {})[key] = [number(f, c, line) for c in "xyz"]
        else:
            raise CampaignError(f"unknown protocol {_show(proto)} (gauge, configuration)", file,
                                line, at["protocol"] + 1)
    _check_reading_units(gauge, conf, commanded, file)
    return {model: _figures(gauge.get(model), conf.get(model), target.get(model))
            for model in sorted(set(gauge) | set(conf))}


def _check_reading_units(gauge, conf, commanded, file) -> None:
    """Readings in the wrong unit are refused: the moved lengths against the commanded
    ones, and the distances between the poses' measured centroids against those between
    their commanded positions (in any fixed frame, distances are the same)."""
    from ..fit.verdict import PHYSICAL_FLOOR_MM
    from ..measurements.units import check_scale

    L = [r for m in gauge.values() for rows in m.values() for r in rows]
    gaps = [abs(r[1] - r[0]) for r in L] + [
        float(np.max(np.abs(np.subtract(P, commanded[m][k]))))
        for m, poses in conf.items() for k, pts in poses.items() if k in commanded.get(m, {})
        for P in (p for ps in pts.values() for p in ps)]
    if gaps and max(gaps) < PHYSICAL_FLOOR_MM:
        raise CampaignError(
            "every reading equals the plan's own value (the planned gauge length, the "
            f"commanded x, y, z) to within {PHYSICAL_FLOOR_MM:g} mm: these are not "
            "measurements; fill in what the instrument read", file)
    if L:
        check_scale([r[1] for r in L], [r[0] for r in L], "measured gauge lengths", file)
    for model, poses in conf.items():
        keys = [k for k in poses if k in commanded.get(model, {})]
        if len(keys) < 2:
            continue
        C = np.array([np.mean([P for pts in poses[k].values() for P in pts], axis=0)
                      for k in keys])
        T = np.array([commanded[model][k] for k in keys])
        i, j = np.triu_indices(len(keys), 1)
        check_scale(np.linalg.norm(C[i] - C[j], axis=1), np.linalg.norm(T[i] - T[j], axis=1),
                    "distances between the measured configuration positions", file)


def _figures(gauge, conf, target) -> dict:
    """The paper's figures and ISO 9283's of one model's readings."""
    entry = {}
    if gauge:
        moves = list(gauge.values())
        L = np.array([r[0] for m in moves for r in m])
        M = np.array([r[1] for m in moves for r in m])
        entry["gauge"] = gauge_statistics(M, L)
        entry["gauge"]["iso9283"] = gauge_figures([m[0][0] for m in moves],
                                                  [[r[1] for r in m] for m in moves])
    if conf:
        keys = list(conf)
        entry["configuration"] = configuration_statistics(
            [np.array([P for pts in conf[k].values() for P in pts]) for k in keys],
            [list(conf[k]) for k in keys])
        entry["configuration"]["iso9283"] = configuration_figures(
            [[np.array(pts) for pts in conf[k].values()] for k in keys],
            [target[k] for k in keys] if target else None)
    return entry
