"""Measurement campaigns: the :class:`Campaign` and its validation (the CSV is in
:mod:`symcal.measurements.campaign_csv`).

The header is ``kind,group,q1,...,qn,x,y,z,length`` (DESIGN.md), optionally
followed by ``std_xy,std_z``: each point or distance row's own predicted std
[mm] (lateral and along z, as ``symcal measure`` writes them; empty for none):

- ``point`` rows: the camera saw the sphere of ``group``; ``x, y, z`` is the
  sphere centre measured in the camera frame [mm]; ``length`` is empty.
- ``distance`` rows: exactly two rows share a ``group``; ``length`` [mm] is
  the gauge distance between the two sphere positions, equal on both rows.
- ``contact`` rows: the tool point (a ball centre) sat in the fixed socket of
  ``group``; ``x, y, z`` is an extra offset of the contact point in the tool
  frame [mm] (normally 0, 0, 0); ``length`` is empty.
- ``spacing`` rows: the known distance ``length`` [mm] between the centres of
  two sockets, named in ``group`` as ``A~B`` (two contact groups); the joint
  and x, y, z fields are empty.
- ``tracker`` rows: an external instrument (laser tracker, optical CMM, motion
  capture) measured the position ``x, y, z`` [mm] of a target on the flange,
  in the instrument's own frame. ``group`` is ``STATION/TARGET``: the station
  (one placement of the instrument, with its own unknown frame) and the target
  (one reflector of a nest, with its own unknown offset on the flange).
- ``tracker_pose`` rows: the same with the target's orientation too, as a unit
  quaternion in the optional columns ``qw,qx,qy,qz`` (scalar first) after
  ``length`` (see :mod:`symcal.measurements.campaign_csv`).

Lines starting with ``#`` and blank lines are ignored. Every error names the
file, the line and the column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CampaignError

__all__ = ["Campaign", "KINDS", "TRACKER_KINDS", "TRACKER_SEP",
           "POSE_KINDS", "SPACING_SEP", "MIN_POINT_ROWS", "MIN_CONTACT_ROWS"]

#: Measurement kinds this version understands.
KINDS = ("point", "distance", "contact", "spacing", "tracker", "tracker_pose")
#: Kinds whose rows carry joint angles (a spacing row carries none).
POSE_KINDS = ("point", "distance", "contact", "tracker", "tracker_pose")
#: Kinds measured by an external instrument in its own frame.
TRACKER_KINDS = ("tracker", "tracker_pose")
#: Separator of station and target in a tracker row's group: ``S1/T2``.
TRACKER_SEP = "/"
#: Separator of the two contact groups a spacing row joins: ``front/0~front/1``.
SPACING_SEP = "~"
#: A sphere group needs at least this many point rows (3 unknowns per sphere).
MIN_POINT_ROWS = 3
#: A socket group needs at least this many contact rows (3 residuals each).
MIN_CONTACT_ROWS = 2


@dataclass(frozen=True)
class Campaign:
    """Observations of one measurement campaign.

    Attributes
    ----------
    kind : ndarray of str, shape (n_rows,)
    group : ndarray of str, shape (n_rows,)
    q : ndarray, shape (n_rows, n_joints), [deg]
    xyz : ndarray, shape (n_rows, 3), [mm]
        Sphere centre measured in the camera frame.
    length : ndarray, shape (n_rows,), [mm]
        Gauge length of distance rows, NaN for point rows.
    line : ndarray of int, shape (n_rows,)
        CSV line number of each row (1-based, the header is line 1), or the
        1-based row index for campaigns built in memory.
    source : str
    std : ndarray, shape (n_rows, 2), [mm], or None
        The measurement's own predicted std per row (``symcal measure``), lateral
        (of x and y) and along z; NaN where a row has none. The solve adds it in
        quadrature to the kind's sigma (the robot's and the setup's share).
    quat : ndarray, shape (n_rows, 4), or None
        The measured orientation of a ``tracker_pose`` row's target in the
        instrument frame, a unit quaternion ``(qw, qx, qy, qz)``; NaN elsewhere.
    """

    kind: np.ndarray
    group: np.ndarray
    q: np.ndarray
    xyz: np.ndarray
    length: np.ndarray
    line: np.ndarray
    source: str = "<memory>"
    std: np.ndarray | None = None
    quat: np.ndarray | None = None

    def __post_init__(self):
        for name in ("kind", "group", "q", "xyz", "length", "line"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.std is not None:
            arr = np.array(self.std, dtype=float).reshape(-1, 2)
            if not np.any(np.isfinite(arr)):
                arr = None
            else:
                arr.setflags(write=False)
            object.__setattr__(self, "std", arr)
        if self.quat is not None:
            arr = np.array(self.quat, dtype=float).reshape(-1, 4)
            arr.setflags(write=False)
            object.__setattr__(self, "quat", arr if np.any(np.isfinite(arr)) else None)

    def row_std(self, column: int = 0) -> np.ndarray:
        """Each row's own std [mm] (0 where it has none): column 0 lateral, 1 along z."""
        if self.std is None:
            return np.zeros(self.n_rows)
        return np.nan_to_num(self.std[:, column], nan=0.0)

    @property
    def n_rows(self) -> int:
        return len(self.kind)

    @property
    def n_joints(self) -> int:
        return self.q.shape[1]

    @property
    def point_rows(self) -> np.ndarray:
        return np.flatnonzero(self.kind == "point")

    @property
    def sphere_groups(self) -> tuple[str, ...]:
        """Point-constraint groups in order of first appearance."""
        return tuple(map(str, dict.fromkeys(self.group[self.kind == "point"])))

    @property
    def contact_groups(self) -> tuple[str, ...]:
        """Contact (socket) groups in order of first appearance."""
        return tuple(map(str, dict.fromkeys(self.group[self.kind == "contact"])))

    @property
    def centre_groups(self) -> tuple[tuple[str, str], ...]:
        """Every group with a free centre, ``(kind, group)``: spheres first, then sockets."""
        return tuple(("point", g) for g in self.sphere_groups) + \
            tuple(("contact", g) for g in self.contact_groups)

    @property
    def spacing_rows(self) -> np.ndarray:
        return np.flatnonzero(self.kind == "spacing")

    def spacing_pairs(self) -> list:
        """``[(row, group_a, group_b, length)]`` of the spacing rows."""
        out = []
        for i in self.spacing_rows:
            a, _, b = str(self.group[i]).partition(SPACING_SEP)
            out.append((int(i), a, b, float(self.length[i])))
        return out

    @property
    def has_length_reference(self) -> bool:
        """A distance pair or a socket spacing fixes the global length scale."""
        return bool(np.any(self.kind == "distance") or np.any(self.kind == "spacing"))

    @property
    def pose_rows(self) -> np.ndarray:
        """Rows that carry joint angles."""
        return np.flatnonzero(self.kind != "spacing")

    @property
    def distance_pairs(self) -> np.ndarray:
        """Row indices of the distance pairs, shape (n_pairs, 2)."""
        rows = np.flatnonzero(self.kind == "distance")
        _, first, inverse = np.unique(self.group[rows], return_index=True, return_inverse=True)
        order = np.argsort(np.argsort(first))[inverse]  # group rank by first appearance
        rows = rows[np.lexsort((rows, order))]
        return rows.reshape(-1, 2) if len(rows) % 2 == 0 else rows[: len(rows) // 2 * 2].reshape(-1, 2)

    @property
    def tracker_rows(self) -> np.ndarray:
        """Rows measured by an external instrument (``tracker``, ``tracker_pose``)."""
        return np.flatnonzero(np.isin(self.kind, TRACKER_KINDS))

    def station_target(self, rows=None) -> tuple[np.ndarray, np.ndarray]:
        """``(station, target)`` names of the tracker rows (or of `rows`)."""
        rows = self.tracker_rows if rows is None else np.asarray(rows, int)
        parts = [str(g).partition(TRACKER_SEP) for g in self.group[rows]]
        return (np.array([a for a, _, _ in parts], dtype=str),
                np.array([b for _, _, b in parts], dtype=str))

    @property
    def stations(self) -> tuple[str, ...]:
        """Instrument stations in order of first appearance."""
        return tuple(map(str, dict.fromkeys(self.station_target()[0])))

    @property
    def targets(self) -> tuple[str, ...]:
        """Tracker targets in order of first appearance."""
        return tuple(map(str, dict.fromkeys(self.station_target()[1])))

    def subset(self, rows) -> "Campaign":
        """A campaign with only the given row indices (line numbers are kept)."""
        rows = np.asarray(rows, dtype=int)
        return Campaign(self.kind[rows], self.group[rows], self.q[rows], self.xyz[rows],
                        self.length[rows], self.line[rows], self.source,
                        None if self.std is None else self.std[rows],
                        None if self.quat is None else self.quat[rows])

    def with_xyz(self, xyz) -> "Campaign":
        """The same poses with other measurements (e.g. a new noise draw)."""
        xyz = np.asarray(xyz, dtype=float)
        if xyz.shape != self.xyz.shape:
            raise ValueError(f"xyz must have shape {self.xyz.shape}, got {xyz.shape}")
        return Campaign(self.kind, self.group, self.q, xyz, self.length, self.line, self.source,
                        self.std, self.quat)

    def validate(self, n_joints: int | None = None) -> "Campaign":
        """Check the structure; raise :class:`CampaignError` naming the row."""
        validate_structure(self, n_joints)
        return self


def header_for(n_joints: int) -> list[str]:
    return ["kind", "group", *[f"q{i}" for i in range(1, n_joints + 1)], "x", "y", "z", "length"]


def validate_structure(c: Campaign, n_joints: int | None = None) -> None:
    file = c.source
    if c.n_rows == 0:
        raise CampaignError("no observations", file)
    if n_joints is not None and c.n_joints != n_joints:
        raise CampaignError(f"the campaign has {c.n_joints} joint columns but the model has "
                            f"{n_joints} joints", file, 1)
    bad_kind = np.flatnonzero(~np.isin(c.kind, KINDS))
    if len(bad_kind):
        i = bad_kind[0]
        raise CampaignError(f"unknown kind {_show(c.kind[i])} (known: {', '.join(KINDS)})", file,
                            int(c.line[i]), 1)
    grouped = c.kind != "spacing"
    if not grouped.any():
        raise CampaignError("no observations with joint angles (only spacing rows)", file)
    c_group, c_kind, c_line = c.group[grouped], c.kind[grouped], c.line[grouped]
    names, first, inverse, counts = np.unique(c_group, return_index=True, return_inverse=True,
                                              return_counts=True)
    kinds = c_kind[first]
    mixed = np.flatnonzero(c_kind != kinds[inverse])
    if len(mixed):
        i = mixed[0]
        g = str(c_group[i])
        raise CampaignError(f"group {_show(g)} is used by both {kinds[inverse[i]]} and "
                            f"{c_kind[i]} rows", file, int(c_line[i]), 2)
    for k in np.argsort(first):  # groups in order of first appearance
        g, n_rows, line0 = str(names[k]), int(counts[k]), int(c_line[first[k]])
        if kinds[k] == "distance":
            if n_rows != 2:
                rows = np.flatnonzero(inverse == k)
                raise CampaignError(f"distance group {_show(g)} has {n_rows} rows; it needs "
                                    f"exactly 2 (lines {', '.join(str(int(c_line[r])) for r in rows)})",
                                    file, line0, 2)
        elif kinds[k] == "point" and n_rows < MIN_POINT_ROWS:
            raise CampaignError(f"sphere group {_show(g)} has {n_rows} point rows; it needs at "
                                f"least {MIN_POINT_ROWS} to fix its 3 unknown coordinates",
                                file, line0, 2)
        elif kinds[k] == "contact" and n_rows < MIN_CONTACT_ROWS:
            raise CampaignError(f"socket group {_show(g)} has {n_rows} contact rows; it needs at "
                                f"least {MIN_CONTACT_ROWS}", file, line0, 2)
    contact = set(c.contact_groups)
    for i, a, b, L in c.spacing_pairs():
        line = int(c.line[i])
        if not a or not b or a == b:
            raise CampaignError(f"a spacing row names two different socket groups as "
                                f"A{SPACING_SEP}B, got {_show(str(c.group[i]))}", file, line, 2)
        for g in (a, b):
            if g not in contact:
                raise CampaignError(f"spacing {_show(str(c.group[i]))}: {_show(g)} is not a "
                                    "contact group of this campaign", file, line, 2)
        if not (np.isfinite(L) and L > 0):
            raise CampaignError(f"spacing length must be positive, got {L}", file, line, "length")
    _validate_tracker(c)
    pairs = c.distance_pairs
    if len(pairs):
        L1, L2 = c.length[pairs[:, 0]], c.length[pairs[:, 1]]
        differ = np.flatnonzero(L1 != L2)
        if len(differ):
            a, b = pairs[differ[0]]
            raise CampaignError(f"distance group {_show(str(c.group[a]))}: length "
                                f"{float(c.length[b])} differs from {float(c.length[a])} on line "
                                f"{int(c.line[a])}", file, int(c.line[b]), "length")


def _validate_tracker(c: Campaign) -> None:
    """Tracker groups are ``STATION/TARGET``; a target is a position or a pose target, not
    both; pose rows carry a quaternion. Camera and contact rows may stand beside them
    (one identification solves them all)."""
    rows = c.tracker_rows
    if not len(rows):
        return
    station, target = c.station_target(rows)
    kind_of = {}
    for i, s, t in zip(rows, station, target):
        if not s or not t or TRACKER_SEP in t:
            raise CampaignError(f"a tracker row's group is STATION{TRACKER_SEP}TARGET (e.g. "
                                f"S1{TRACKER_SEP}T1), got {_show(str(c.group[i]))}", c.source,
                                int(c.line[i]), 2)
        k = kind_of.setdefault(t, str(c.kind[i]))
        if k != c.kind[i]:
            raise CampaignError(f"target {_show(t)} is measured by both {k} and {c.kind[i]} "
                                "rows: a target is a position or a pose target", c.source,
                                int(c.line[i]), 1)
        if c.kind[i] == "tracker_pose" and (c.quat is None or not np.all(np.isfinite(c.quat[i]))):
            raise CampaignError("a tracker_pose row needs its orientation qw,qx,qy,qz",
                                c.source, int(c.line[i]), 1)


def _show(text: str, most: int = 40) -> str:
    """A user's text for a message: quoted, escaped, and cut to `most` characters."""
    text = str(text)
    return repr(text if len(text) <= most else text[:most - 3] + "...")
