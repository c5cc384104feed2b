"""MUKCa joint logs (ball in sockets) -> a symcal contact campaign.

The public data of the MUKCa method ("multi-position kinematic calibration",
``platonics-delft/kinematics_calibration``) hold, for each position of a plate
with two sockets, ``hole_0.csv`` and ``hole_1.csv``: one configuration a row,
comma-separated, no header, joint angles in radians. Each file becomes the
contact group ``<position>/<h>`` (angles in degrees), the two sockets of each
position are joined by a ``spacing`` row, and ``comments.txt`` is kept as
``#`` lines.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..campaign import SPACING_SEP, Campaign
from ...errors import CampaignError, InputError

__all__ = ["campaign_from_mukca"]

_HOLE = re.compile(r"^hole_(\d+)\.csv$")


def _read_hole(path: Path, n_joints: int | None):
    rows = []
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CampaignError("not UTF-8 text", str(path)) from None
    if "\x00" in text:
        raise CampaignError("binary data (NUL byte)", str(path))
    for line, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        fields = raw.split(",")
        if n_joints is None:
            n_joints = len(fields)
        if len(fields) != n_joints:
            raise CampaignError(f"{len(fields)} joint angles, expected {n_joints} (as on the "
                                "first row)", str(path), line, min(len(fields), n_joints) + 1)
        vals = []
        for col, f in enumerate(fields, start=1):
            try:
                v = float(f)
            except ValueError:
                raise CampaignError(f"{f.strip()[:30]!r} is not a number", str(path), line,
                                    col) from None
            if not math.isfinite(v):
                raise CampaignError(f"{f.strip()[:30]!r} is not finite", str(path), line, col)
            if abs(v) > 4 * math.pi:
                raise CampaignError(f"{v:g} rad is more than two turns: MUKCa logs are in "
                                    "radians; is this file in degrees?", str(path), line, col)
            vals.append(v)
        rows.append((line, vals))
    if not rows:
        raise CampaignError("no configurations", str(path))
    return rows, n_joints


def campaign_from_mukca(folder, spacing: float | None = 50.0):
    """Read a MUKCa robot folder (``<position>/hole_h.csv``).

    Parameters
    ----------
    folder : str or Path
    spacing : float or None, [mm]
        The socket spacing of each plate; None adds no spacing rows.

    Returns
    -------
    campaign : Campaign
        Line numbers count the rows of the campaign CSV it is written to.
    comments : list of str
        ``position: text`` for every ``comments.txt``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder (expected a MUKCa robot folder with "
                         "<position>/hole_0.csv, hole_1.csv)")
    if spacing is not None and not (math.isfinite(spacing) and spacing > 0):
        raise InputError(f"--spacing must be a positive length in mm, got {spacing}")
    positions = sorted(p for p in folder.iterdir() if p.is_dir())
    kinds, groups, qs, sources = [], [], [], []
    comments, n_joints = [f"imported by symcal from the MUKCa folder {folder}"], None
    used = []
    for pos in positions:
        holes = sorted((int(m.group(1)), f) for f in pos.iterdir()
                       if (m := _HOLE.match(f.name)) and f.is_file())
        if not holes:
            continue
        if len(holes) != 2:
            have = ", ".join(f.name for _, f in holes)
            raise InputError(f"{pos}: expected hole_0.csv and hole_1.csv, found {have}")
        for h, f in holes:
            rows, n_joints = _read_hole(f, n_joints)
            for line, vals in rows:
                kinds.append("contact"), groups.append(f"{pos.name}/{h}")
                qs.append(np.degrees(vals)), sources.append(f"{f}:{line}")
        used.append((pos.name, [h for h, _ in holes]))
        note = pos / "comments.txt"
        if note.is_file():
            text = " ".join(note.read_text(encoding="utf-8", errors="replace").split())
            comments.append(f"{pos.name}: {text}")
    if not used:
        nested = sorted(p.name for p in positions if any(p.glob("*/hole_*.csv")))
        hint = (f"; it holds robot folders ({', '.join(nested[:4])}): give one of them"
                if nested else "; it is a position folder (it holds hole_h.csv files): give "
                "its parent, the robot's folder" if any(Path(folder).glob("hole_*.csv"))
                else "")
        raise InputError(f"{folder}: no <position>/hole_h.csv files found{hint}")
    if spacing is not None:
        for name, (h0, h1) in used:
            kinds.append("spacing"), groups.append(f"{name}/{h0}{SPACING_SEP}{name}/{h1}")
            qs.append(np.full(n_joints, np.nan)), sources.append("")
    n = len(kinds)
    kinds = np.array(kinds)
    xyz = np.where((kinds == "spacing")[:, None], np.nan, 0.0) * np.ones((n, 3))
    length = np.where(kinds == "spacing", spacing if spacing is not None else np.nan, np.nan)
    line0 = 2 + len(comments)  # the CSV's comment lines and header come first
    c = Campaign(kinds, np.array(groups), np.array(qs), xyz, length,
                 np.arange(line0, line0 + n), str(folder))
    return c.validate(n_joints), comments
