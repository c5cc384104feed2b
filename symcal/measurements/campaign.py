"""Measurement campaigns: reading and writing the campaign CSV, with validation.

The header is ``kind,group,q1,...,qn,x,y,z,length`` (DESIGN.md):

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

Lines starting with ``#`` and blank lines are ignored. Every error names the
file, the line and the column.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..errors import CampaignError

__all__ = ["Campaign", "campaign_from_csv", "campaign_to_csv", "csv_rows", "csv_table", "KINDS",
           "POSE_KINDS", "SPACING_SEP", "MIN_POINT_ROWS", "MIN_CONTACT_ROWS"]

#: Measurement kinds this version understands.
KINDS = ("point", "distance", "contact", "spacing")
#: Kinds whose rows carry joint angles (a spacing row carries none).
POSE_KINDS = ("point", "distance", "contact")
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
    """

    kind: np.ndarray
    group: np.ndarray
    q: np.ndarray
    xyz: np.ndarray
    length: np.ndarray
    line: np.ndarray
    source: str = "<memory>"

    def __post_init__(self):
        for name in ("kind", "group", "q", "xyz", "length", "line"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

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

    def subset(self, rows) -> "Campaign":
        """A campaign with only the given row indices (line numbers are kept)."""
        rows = np.asarray(rows, dtype=int)
        return Campaign(self.kind[rows], self.group[rows], self.q[rows], self.xyz[rows],
                        self.length[rows], self.line[rows], self.source)

    def with_xyz(self, xyz) -> "Campaign":
        """The same poses with other measurements (e.g. a new noise draw)."""
        xyz = np.asarray(xyz, dtype=float)
        if xyz.shape != self.xyz.shape:
            raise ValueError(f"xyz must have shape {self.xyz.shape}, got {xyz.shape}")
        return Campaign(self.kind, self.group, self.q, xyz, self.length, self.line, self.source)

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
    pairs = c.distance_pairs
    if len(pairs):
        L1, L2 = c.length[pairs[:, 0]], c.length[pairs[:, 1]]
        differ = np.flatnonzero(L1 != L2)
        if len(differ):
            a, b = pairs[differ[0]]
            raise CampaignError(f"distance group {_show(str(c.group[a]))}: length "
                                f"{float(c.length[b])} differs from {float(c.length[a])} on line "
                                f"{int(c.line[a])}", file, int(c.line[b]), "length")


def _sniff_binary(data: bytes, file: str) -> str:
    nul = data.find(b"\x00")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise CampaignError("binary data (NUL byte), not a CSV text file", file, line)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise CampaignError("not UTF-8 text (binary data?)", file, line, col) from None


def csv_rows(path) -> list:
    """The rows of a CSV text file as ``[(line, fields)]``, without comments and blank lines.

    Raises
    ------
    CampaignError
        For a missing file, a folder, binary or non-UTF-8 data, an empty file
        or malformed CSV, with the file and the line.
    """
    file = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise CampaignError("no such file", file) from None
    except IsADirectoryError:
        raise CampaignError("is a directory, not a CSV file", file) from None
    except OSError as exc:
        raise CampaignError(f"cannot read the file ({exc.strerror})", file) from None
    text = _sniff_binary(data, file)
    if not text.strip():
        raise CampaignError("the file is empty", file)
    reader = csv.reader(io.StringIO(text, newline=None))
    out = []
    try:
        for fields in reader:
            if not fields or all(not f.strip() for f in fields) or fields[0].lstrip().startswith("#"):
                continue
            out.append((reader.line_num, fields))
    except csv.Error as exc:
        raise CampaignError(f"malformed CSV ({exc})", file, reader.line_num + 1) from None
    return out


def csv_table(path, what: str):
    """``(header_line, header, rows)`` of a headed CSV file (see :func:`csv_rows`).

    The header fields are stripped; `what` names the file kind in the error
    for a file with no header.
    """
    rows = csv_rows(path)
    if not rows:
        raise CampaignError(f"no header and no rows (only blank or comment lines): not {what}",
                            str(path))
    line0, header = rows[0]
    return line0, [h.strip() for h in header], rows[1:]


def campaign_from_csv(path, n_joints: int | None = None) -> Campaign:
    """Read and validate a campaign CSV.

    Parameters
    ----------
    path : str or Path
    n_joints : int, optional
        The model's joint count; the header must then have exactly
        ``q1..q{n_joints}``.

    Raises
    ------
    CampaignError
        With the file, line and column of the first problem found.
    """
    file = str(path)
    header, header_line = None, 0
    rows = []
    for line, fields in csv_rows(path):
        if header is None:
            header, header_line = [f.strip() for f in fields], line
            _check_header(header, n_joints, file, line)
            continue
        rows.append((line, fields))
    if header is None:
        raise CampaignError("the file has no header", file)
    if not rows:
        raise CampaignError("no observations: the file has a header only", file, header_line)
    nq = len(header) - 6
    kinds, groups, q, xyz, length, lines = [], [], [], [], [], []
    for line, fields in rows:
        if len(fields) != len(header):
            what = "short" if len(fields) < len(header) else "long"
            col = min(len(fields), len(header)) + 1
            raise CampaignError(f"row is too {what}: {len(fields)} fields, the header has "
                                f"{len(header)}", file, line, col)
        kind, group = fields[0].strip(), fields[1].strip()
        if kind not in KINDS:
            raise CampaignError(f"unknown kind {_show(kind)} (known: {', '.join(KINDS)})", file,
                                line, 1)
        if not group:
            raise CampaignError("empty group name", file, line, 2)
        raw_len = fields[-1].strip()
        if kind == "spacing":
            for j in range(2, 2 + nq + 3):
                if fields[j].strip():
                    raise CampaignError(f"a spacing row has no {header[j]}, got "
                                        f"{_show(fields[j])}", file, line, j + 1)
            nums = [math.nan] * (nq + 3)
        else:
            nums = [_number(fields[j], file, line, j + 1, header[j]) for j in range(2, 2 + nq + 3)]
        if kind in ("point", "contact"):
            if raw_len:
                raise CampaignError(f"a {kind} row has no length, got {_show(raw_len)}", file,
                                    line, len(header))
            L = math.nan
        else:
            if not raw_len:
                raise CampaignError(f"a {kind} row needs its length (mm)", file, line,
                                    len(header))
            L = _number(raw_len, file, line, len(header), "length")
            if L <= 0:
                raise CampaignError(f"the length must be positive, got {L}", file, line,
                                    len(header))
        kinds.append(kind)
        groups.append(group)
        q.append(nums[:nq])
        xyz.append(nums[nq:])
        length.append(L)
        lines.append(line)
    c = Campaign(np.array(kinds), np.array(groups), np.array(q, dtype=float).reshape(-1, nq),
                 np.array(xyz, dtype=float), np.array(length), np.array(lines), file)
    validate_structure(c, n_joints)
    return c


def _show(text: str, most: int = 40) -> str:
    """A user's text for a message: quoted, escaped, and cut to `most` characters."""
    text = str(text)
    return repr(text if len(text) <= most else text[:most - 3] + "...")


def _check_header(header, n_joints, file, line):
    if header[:2] != ["kind", "group"]:
        raise CampaignError(f"the header must start with kind,group; got "
                            f"{_show(','.join(header[:2]))}", file, line, 1)
    if len(header) < 7 or header[-4:] != ["x", "y", "z", "length"]:
        raise CampaignError("the header must end with x,y,z,length; got "
                            f"{_show(','.join(header[-4:]))}", file, line, max(1, len(header) - 3))
    nq = len(header) - 6
    expected = header_for(nq)
    for j, (got, want) in enumerate(zip(header, expected), start=1):
        if got != want:
            raise CampaignError(f"expected column {want!r}, got {_show(got)}", file, line, j)
    if n_joints is not None and nq != n_joints:
        col = 3 + min(nq, n_joints)
        raise CampaignError(f"the header has {nq} joint columns (q1..q{nq}) but the model has "
                            f"{n_joints} joints", file, line, col)


def _number(text: str, file, line, col, name) -> float:
    s = text.strip()
    try:
        v = float(s)
    except ValueError:
        raise CampaignError(f"{name}: {_show(text)} is not a number", file, line, col) from None
    if not math.isfinite(v):
        raise CampaignError(f"{name}: {_show(text)} is not finite", file, line, col)
    return v


def _fmt(x: float) -> str:
    return "" if math.isnan(x) else repr(float(x))


def campaign_to_csv(c: Campaign, path, comments=()) -> None:
    """Write a campaign CSV atomically (shortest round-trip float repr).

    `comments` are written first, each as a ``#`` line.
    """
    with atomic_write(path, newline="") as fh:
        for text in comments:
            for line in str(text).splitlines() or [""]:
                fh.write(f"# {line}".rstrip() + "\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header_for(c.n_joints))
        for i in range(c.n_rows):
            w.writerow([c.kind[i], c.group[i], *map(_fmt, c.q[i]), *map(_fmt, c.xyz[i]),
                        _fmt(c.length[i])])
