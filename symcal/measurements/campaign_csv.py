"""The campaign CSV: reading (with an error that names the file, line and column) and writing.

The format is described in :mod:`symcal.measurements.campaign`. Two groups of
optional columns may follow ``length``, in this order: ``qw,qx,qy,qz``, the
measured orientation of a ``tracker_pose`` row's target in the instrument frame
as a unit quaternion, scalar first (what tracker and motion-capture software
export; its norm must be 1 within 1e-3, it is normalised, and ``q`` and ``-q``
are the same rotation), empty on other rows; then ``std_xy,std_z``.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..errors import CampaignError
from .campaign import KINDS, Campaign, _show, header_for, validate_structure

__all__ = ["campaign_from_csv", "campaign_to_csv", "csv_rows", "csv_table", "STD_COLUMNS",
           "QUAT_COLUMNS"]

#: Optional last columns: each measured row's own predicted std [mm], lateral and along z.
STD_COLUMNS = ["std_xy", "std_z"]
#: Optional columns after ``length``: a tracker_pose row's orientation (unit quaternion).
QUAT_COLUMNS = ["qw", "qx", "qy", "qz"]
#: How far from 1 a quaternion's norm may be (rounding in the instrument's export).
QUAT_NORM_TOL = 1e-3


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
            if not out:
                _check_separator(fields, file, reader.line_num)
            out.append((reader.line_num, fields))
    except csv.Error as exc:
        raise CampaignError(f"malformed CSV ({exc})", file, reader.line_num + 1) from None
    return out


def _check_separator(fields, file, line) -> None:
    """A first row that is one field holding semicolons or tabs: another separator."""
    if len(fields) == 1:
        for sep, name in ((";", "semicolons"), ("\t", "tabs")):
            if fields[0].count(sep) >= 1:
                raise CampaignError(f"the fields are separated by {name}: symcal reads "
                                    "comma-separated files (export as CSV with commas, and a "
                                    "point as the decimal mark)", file, line)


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
        if header is None:  # the column names in any case: KIND,GROUP,Q1 is kind,group,q1
            header, header_line = [f.strip().lower() for f in fields], line
            _check_header(header, n_joints, file, line)
            continue
        if [f.strip().lower() for f in fields] == header:
            raise CampaignError("the header row again (two files joined?): remove it", file,
                                line, 1)
        rows.append((line, fields))
    if header is None:
        raise CampaignError("the file has no header", file)
    if not rows:
        raise CampaignError("no observations: the file has a header only", file, header_line)
    n_std = len(STD_COLUMNS) if header[-len(STD_COLUMNS):] == STD_COLUMNS else 0
    n_quat = len(QUAT_COLUMNS) if _has_quat(header) else 0
    nq = len(header) - 6 - n_std - n_quat
    kinds, groups, q, xyz, length, lines, std, quat = [], [], [], [], [], [], [], []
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
        std.append(_row_std(fields, header, n_std, kind, file, line))
        fields = fields[:len(fields) - n_std]
        quat.append(_row_quat(fields, header, n_quat, kind, file, line))
        fields = fields[:len(fields) - n_quat]
        raw_len = fields[-1].strip()
        if kind == "spacing":
            for j in range(2, 2 + nq + 3):
                if fields[j].strip():
                    raise CampaignError(f"a spacing row has no {header[j]}, got "
                                        f"{_show(fields[j])}", file, line, j + 1)
            nums = [math.nan] * (nq + 3)
        else:
            nums = [_number(fields[j], file, line, j + 1, header[j]) for j in range(2, 2 + nq + 3)]
        L = _row_length(kind, raw_len, file, line, len(fields))
        kinds.append(kind)
        groups.append(group)
        q.append(nums[:nq])
        xyz.append(nums[nq:])
        length.append(L)
        lines.append(line)
    c = Campaign(np.array(kinds), np.array(groups), np.array(q, dtype=float).reshape(-1, nq),
                 np.array(xyz, dtype=float), np.array(length), np.array(lines), file,
                 np.array(std, dtype=float) if n_std else None,
                 np.array(quat, dtype=float) if n_quat else None)
    validate_structure(c, n_joints)
    return c


def _row_length(kind, raw_len, file, line, col) -> float:
    """The row's ``length`` [mm]: empty for point, contact and tracker rows, positive else."""
    if kind in ("point", "contact", "tracker", "tracker_pose"):
        if raw_len:
            raise CampaignError(f"a {kind} row has no length, got {_show(raw_len)}", file,
                                line, col)
        return math.nan
    if not raw_len:
        raise CampaignError(f"a {kind} row needs its length (mm)", file, line, col)
    L = _number(raw_len, file, line, col, "length")
    if L <= 0:
        raise CampaignError(f"the length must be positive, got {L}", file, line, col)
    return L


def _has_quat(header) -> bool:
    if header[-len(STD_COLUMNS):] == STD_COLUMNS:
        header = header[:-len(STD_COLUMNS)]
    return header[-len(QUAT_COLUMNS):] == QUAT_COLUMNS


def _row_quat(fields, header, n_quat, kind, file, line) -> list:
    """The row's unit quaternion ``qw, qx, qy, qz`` (NaN when the row has none), checked
    and normalised."""
    if not n_quat:
        return [math.nan] * 4
    cols = range(len(fields) - n_quat, len(fields))
    raw = [fields[j].strip() for j in cols]
    if kind != "tracker_pose":
        for j, r in zip(cols, raw):
            if r:
                raise CampaignError(f"{header[j]} is for tracker_pose rows (a measured "
                                    f"orientation); a {kind} row has none, got {_show(r)}",
                                    file, line, j + 1)
        return [math.nan] * 4
    for j, r in zip(cols, raw):
        if not r:
            raise CampaignError(f"a tracker_pose row needs its orientation: {header[j]} is "
                                "empty", file, line, j + 1)
    v = [_number(r, file, line, j + 1, header[j]) for j, r in zip(cols, raw)]
    norm = math.sqrt(sum(x * x for x in v))
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        raise CampaignError(f"the quaternion qw,qx,qy,qz has norm {norm:.6g}, not 1 (a unit "
                            "quaternion, scalar first; degrees or a rotation vector in these "
                            "columns?)", file, line, cols[0] + 1)
    s = 1.0 if v[0] >= 0 else -1.0  # q and -q are one rotation: keep qw >= 0
    return [s * x / norm for x in v]


def _row_std(fields, header, n_std, kind, file, line) -> list:
    """The row's ``std_xy, std_z`` [mm] (NaN when empty), checked."""
    if not n_std:
        return [math.nan, math.nan]
    out = []
    for j in range(len(header) - n_std, len(header)):
        raw = fields[j].strip()
        if not raw:
            out.append(math.nan)
            continue
        if kind not in ("point", "distance"):
            raise CampaignError(f"{header[j]} is for point and distance rows (a measured "
                                f"sphere); a {kind} row has none, got {_show(raw)}", file, line,
                                j + 1)
        v = _number(raw, file, line, j + 1, header[j])
        if v < 0:
            raise CampaignError(f"{header[j]} must be >= 0 (a std in mm), got {v}", file, line,
                                j + 1)
        out.append(v)
    return out


def _check_header(header, n_joints, file, line):
    if header[-len(STD_COLUMNS):] == STD_COLUMNS:
        header = header[:-len(STD_COLUMNS)]
    if header[-len(QUAT_COLUMNS):] == QUAT_COLUMNS:
        header = header[:-len(QUAT_COLUMNS)]
    if header[:2] != ["kind", "group"]:
        raise CampaignError(f"the header must start with kind,group; got "
                            f"{_show(','.join(header[:2]))}", file, line, 1)
    if len(header) < 7 or header[-4:] != ["x", "y", "z", "length"]:
        raise CampaignError("the header must end with x,y,z,length (optionally followed by "
                            f"qw,qx,qy,qz and {','.join(STD_COLUMNS)}); got {_show(','.join(header[-4:]))}", file,
                            line, max(1, len(header) - 3))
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

    Parameters
    ----------
    c : Campaign
        The rows (joint angles [deg], x, y, z and length [mm]).
    path : str or path
        The CSV to write.
    comments : sequence of str
        Written first, each as a ``#`` line.
    """
    with atomic_write(path, newline="") as fh:
        for text in comments:
            for line in str(text).splitlines() or [""]:
                fh.write(f"# {line}".rstrip() + "\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header_for(c.n_joints) + (QUAT_COLUMNS if c.quat is not None else [])
                   + (STD_COLUMNS if c.std is not None else []))
        for i in range(c.n_rows):
            w.writerow([c.kind[i], c.group[i], *map(_fmt, c.q[i]), *map(_fmt, c.xyz[i]),
                        _fmt(c.length[i])] + ([] if c.quat is None else [*map(_fmt, c.quat[i])])
                       + ([] if c.std is None else [*map(_fmt, c.std[i])]))
