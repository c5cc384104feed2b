"""Checks on a command's files before any work: nothing a failed run could harm.

Every ``symcal`` subcommand declares which of its arguments are input files,
output files and plots (:class:`FileRoles`, set as the parser default
``files``). Before the command runs, :func:`check_files` refuses, with one
line naming the option:

- an output that is one of the inputs (it would be destroyed), or the same
  file as another output;
- an output whose folder does not exist or cannot be written (tried with a temporary
  file), an output that is a folder or is named like one (``models/``), an existing
  output that is read-only;
- a plot whose extension matplotlib cannot write;
- an input that is a pipe or a device (reading it could block forever).

So a mistyped command line exits 2 and leaves every file as it was.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

__all__ = ["FileRoles", "plot_formats", "check_files"]

def plot_formats() -> frozenset:
    """The extensions this matplotlib writes (imported only when a plot is asked for)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return frozenset(FigureCanvasBase.get_supported_filetypes())


@dataclass(frozen=True)
class FileRoles:
    """The argument names (argparse ``dest``) of a subcommand's files.

    Attributes
    ----------
    inputs : tuple of str
        Files (or lists of files) the command reads.
    outputs : tuple of str
        Files the command writes.
    plots : tuple of str
        Outputs that are figures (their extension is checked too).
    folders : tuple of str
        Output folders (created if missing; never equal to an input).
    positional : tuple of str
        Which of these are positional arguments (named without ``--``).
    """

    inputs: tuple = ()
    outputs: tuple = ()
    plots: tuple = ()
    folders: tuple = ()
    positional: tuple = ()


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def _writable(role: str, path: Path, folder: Path) -> None:
    """Refuse an output that cannot be written: its folder refuses a new file (tried), or
    the file exists and is read-only."""
    from .._io import check_writable

    if path.exists() and not path.is_file() and not path.is_dir():
        raise InputError(f"{role} {path}: not a regular file (a device or a pipe); symcal "
                         "writes its outputs by renaming a new file over the old one")
    why = check_writable(folder)
    if why:
        raise InputError(f"{role} {path}: cannot write in the folder {folder} ({why})")
    if path.is_file() and not os.access(path, os.W_OK):
        raise InputError(f"{role} {path}: the file is read-only")


def _example_name(dest: str, raw: str) -> str:
    ext = {"plot": "plot.png", "model_out": "calibrated.toml", "json": "figures.json"}
    return ext.get(dest, "out" + (Path(raw).suffix or ".csv"))


#: Inputs that are folders (a MUKCa robot folder).
FOLDER_INPUTS = ("folder",)


def check_files(args, roles: FileRoles | None):
    """Refuse, before any work, a command line that could harm a file (see the module)."""
    if roles is None:
        return

    def values_raw(dest):
        v = getattr(args, dest, None)
        if v is None or v is False:
            return []
        return [str(x) for x in (v if isinstance(v, (list, tuple)) else [v])]

    def values(dest):
        v = getattr(args, dest, None)
        if v is None or v is False:
            return []
        return [Path(x) for x in (v if isinstance(v, (list, tuple)) else [v])]

    def name(dest):
        return dest.upper() if dest in roles.positional else "--" + dest.replace("_", "-")

    for d in roles.inputs + roles.outputs + roles.plots + roles.folders:
        if any(not raw.strip() for raw in values_raw(d)):  # Path("") is the current folder
            raise InputError(f"{name(d)} is empty: give a file name")
    inputs = [(name(d), p) for d in roles.inputs for p in values(d)]
    for role, p in inputs:  # a pipe or a device would block or never end
        if p.exists() and not p.is_file() and not p.is_dir():
            raise InputError(f"{role} {p}: not a regular file (a pipe or a device); give the "
                             "file itself")
    for d in roles.inputs:
        seen = {}
        for p in values(d):  # one image twice would count as two views of the board
            if d not in FOLDER_INPUTS and p.is_dir():
                raise InputError(f"{name(d)} {p} is a folder: give a file")
            key = p.resolve() if p.exists() else p
            if key in seen:
                also = "" if str(seen[key]) == str(p) else f" (also as {seen[key]})"
                raise InputError(f"{name(d)}: {p} is given twice{also}")
            seen[key] = p
    outputs = [(name(d), p) for d in roles.outputs + roles.plots for p in values(d)]
    for d in roles.plots:
        for p in values(d):
            ext = p.suffix.lower().lstrip(".")
            if ext not in plot_formats():
                raise InputError(f"{name(d)} {p}: matplotlib cannot write "
                                 f"{'.' + ext if ext else 'a file without an extension'}; use "
                                 ".png, .pdf or .svg")
    for d in roles.outputs + roles.plots:
        for raw in values_raw(d):
            if raw.endswith(("/", os.sep)) or Path(raw).is_dir():
                raise InputError(f"{name(d)} {raw} is a folder: give a file name in it, e.g. "
                                 f"{Path(raw) / _example_name(d, raw)}")
    made = [f.absolute() for d in roles.folders for f in values(d)]  # the command makes them
    for role, p in outputs:
        folder = p.parent
        if not folder.is_dir():
            if not any(folder.absolute() == m or m in folder.absolute().parents for m in made):
                raise InputError(f"{role} {p}: the folder {folder} does not exist")
            folder = next(f for f in folder.absolute().parents if f.is_dir())
        _writable(role, p, folder)
    for role, p in [(name(d), p) for d in roles.folders for p in values(d)]:
        if p.exists() and not p.is_dir():
            raise InputError(f"{role} {p} exists and is not a folder")
        existing = next(f for f in (p, *p.absolute().parents) if f.is_dir())
        _writable(role, p, existing)
        for irole, q in inputs:
            if _same(p, q):
                raise InputError(f"{role} {p} is the input {irole}")
    seen: list = []
    for role, p in outputs:
        for irole, q in inputs:
            if _same(p, q):
                raise InputError(f"{role} {p} is the same file as the input {irole}: it would "
                                 "be overwritten")
        for orole, q in seen:
            if _same(p, q):
                raise InputError(f"{role} {p} is the same file as {orole}")
        seen.append((role, p))
