"""File output, all or nothing: every output goes to a temporary file beside its target.

Outside an output batch, :func:`atomic_write` renames the temporary file over
the target when the block ends. Inside :func:`output_batch` (the ``symcal``
command runs every subcommand in one) the renames wait for the end of the
batch, and happen together: a run that fails or is interrupted halfway
leaves every existing output as it was, and writes none of the new ones.
While a batch is open, :func:`staged` gives the temporary file that holds a
path's new content (to read back what the run has written).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path

__all__ = ["atomic_write", "atomic_path", "output_batch", "staged", "staged_folder",
           "check_writable", "read_json", "read_input_bytes", "file_sha256"]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class _Batch:
    """The renames of one batch: ``{target: temporary}`` in order, and the folders made."""

    def __init__(self):
        self.pending: dict = {}
        self.made: list = []

    def commit(self) -> None:
        """Rename every temporary file over its target; if one fails, put back the
        targets already replaced (from hard-linked copies of the old files)."""
        blocked = threading.current_thread() is threading.main_thread()
        if blocked:  # a Ctrl-C now waits until every output is in place
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        done = []  # (target, the old file's copy or None)
        try:
            while self.pending:  # what is not yet renamed stays for abort() to remove
                target, tmp = next(iter(self.pending.items()))
                try:
                    old = _keep_old(target)
                    os.replace(tmp, target)
                except OSError as exc:
                    self._undo(done)
                    raise _output_error(target, exc) from None
                done.append((target, old))
                del self.pending[target]
            for _, old in done:
                if old is not None:
                    with contextlib.suppress(OSError):
                        os.unlink(old)
        finally:
            if blocked:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    @staticmethod
    def _undo(done) -> None:
        for target, old in reversed(done):
            with contextlib.suppress(OSError):
                if old is None:
                    os.unlink(target)
                else:
                    os.replace(old, target)

    def abort(self) -> None:
        for tmp in self.pending.values():
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self.pending.clear()
        for folder in reversed(self.made):  # the folders this run made, if still empty
            with contextlib.suppress(OSError):
                folder.rmdir()


def _keep_old(target: Path):
    """A hard link to the existing `target` beside it (None if there is none)."""
    if not os.path.lexists(target):
        return None
    old = Path(tempfile.mktemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
    try:
        os.link(target, old, follow_symlinks=False)
    except OSError:  # a file system without hard links
        shutil.copy2(target, old, follow_symlinks=False)
    return old


_BATCH: list = []
_STAGES: list = []  # folders of staged_folder: what is written in them is renamed at once


def _output_error(path, exc: OSError):
    from .errors import OutputError

    return OutputError(f"{path}: cannot write ({exc.strerror or exc})")


@contextlib.contextmanager
def output_batch():
    """Hold every rename of :func:`atomic_write` / :func:`atomic_path` until the block
    ends; then rename them all (no exception), or remove every temporary file (an
    exception, ``KeyboardInterrupt`` included). Nested batches join the outer one."""
    if _BATCH:
        yield _BATCH[-1]
        return
    batch = _Batch()
    _BATCH.append(batch)
    try:
        yield batch
    except BaseException:
        batch.abort()
        raise
    else:
        try:
            batch.commit()
        except BaseException:
            batch.abort()
            raise
    finally:
        _BATCH.remove(batch)


def staged(path) -> Path:
    """Where the content of `path` is now: its pending temporary file inside an output
    batch, else `path` itself."""
    path = Path(path)
    if _BATCH:
        return _BATCH[-1].pending.get(path.absolute(), path)
    return path


def _make_folder(folder: Path) -> None:
    missing = []
    for f in (folder, *folder.parents):
        if f.is_dir():
            break
        missing.append(f)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _output_error(folder, exc) from None
    if _BATCH:
        _BATCH[-1].made.extend(reversed(missing))


@contextlib.contextmanager
def atomic_path(path, suffix: str = ".tmp"):
    """A temporary file name beside `path` (ending in `suffix`, for writers that choose
    the format by it) to write to by name; on success it becomes `path`, at once or at
    the end of the output batch. On an exception it is removed and `path` is as it was.
    The file gets the usual permissions (``0666`` less the umask)."""
    path = Path(path)
    if path.exists() and not path.is_file():  # a device (/dev/null), a fifo, a folder
        raise _output_error(path, OSError(0, "not a regular file"))
    _make_folder(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    except OSError as exc:
        raise _output_error(path, exc) from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; outputs follow the umask
        if _BATCH and not any(s in path.absolute().parents for s in _STAGES):
            old = _BATCH[-1].pending.pop(path.absolute(), None)
            if old is not None:  # written twice in one run: the last one counts
                os.unlink(old)
            _BATCH[-1].pending[path.absolute()] = Path(tmp)
        else:
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise _output_error(path, exc) from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", newline: str | None = None):
    """Open a temporary file beside `path`; on success it becomes `path` (see
    :func:`atomic_path`), so a failed run never leaves a half-written file nor
    overwrites a good one."""
    with atomic_path(path) as tmp:
        kwargs = {} if "b" in mode else {"encoding": "utf-8", "newline": newline}
        with open(tmp, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())


@contextlib.contextmanager
def staged_folder(folder, replace: bool = True, option: str = "--out"):
    """A temporary folder inside `folder` for code that writes many files by name; at the
    end every file in it becomes the same path under `folder` (through :func:`atomic_path`,
    so inside an output batch with the batch's other outputs).

    With ``replace=False`` (a command that writes fixed names into a folder the user may
    keep their own files in), nothing is written, and an InputError says why, when a file
    of `folder` would be replaced by a different one, or when a subfolder it fills holds
    other files (``board/*.png`` would mix them in)."""
    folder = Path(folder)
    _make_folder(folder)
    try:
        stage = Path(tempfile.mkdtemp(prefix=".symcal-staging.", dir=folder))
    except OSError as exc:
        raise _output_error(folder, exc) from None
    _STAGES.append(stage.absolute())
    try:
        yield stage
        _STAGES.remove(stage.absolute())
        if not replace:
            _check_no_clash(folder, stage, option)
        for f in sorted(p for p in stage.rglob("*") if p.is_file()):
            with atomic_path(folder / f.relative_to(stage)) as tmp:
                os.replace(f, tmp)
    finally:
        if stage.absolute() in _STAGES:
            _STAGES.remove(stage.absolute())
        shutil.rmtree(stage, ignore_errors=True)


def _check_no_clash(folder: Path, stage: Path, option: str) -> None:
    """InputError if moving `stage`'s files into `folder` would replace a different file
    or mix them with others in a subfolder they fill (see :func:`staged_folder`)."""
    import filecmp

    from .errors import InputError

    new = {f.relative_to(stage): f for f in stage.rglob("*") if f.is_file()}
    clash = sorted(str(r) for r, f in new.items() if (folder / r).exists()
                   and not ((folder / r).is_file() and filecmp.cmp(folder / r, f, shallow=False)))
    tops = sorted({r.parts[0] for r in new if len(r.parts) > 1})
    others = [p for t in tops if (folder / t).is_dir() for p in sorted((folder / t).rglob("*"))
              if p.is_file() and p.relative_to(folder) not in new
              and not p.name.startswith(".symcal-")]
    if not (clash or others):
        return
    what = []
    if clash:
        what.append(f"{len(clash)} file(s) it would replace ({clash[0]}"
                    + (", ..." if len(clash) > 1 else "") + ")")
    if others:
        what.append(f"{len(others)} other file(s) in the folders it fills "
                    f"({others[0].relative_to(folder)}), which its files would be mixed with")
    raise InputError(f"{option} {folder} holds {' and '.join(what)}: nothing written; give "
                     f"an empty folder as {option}, or --force to write there anyway")


def check_writable(folder) -> str | None:
    """Why no file can be created in `folder` (the OS's words), or None if one can:
    tried with a temporary file, which also holds for root and read-only mounts."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".symcal-probe.", dir=folder)
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    os.unlink(tmp)
    return None


def read_json(path, what: str):
    """Parse a JSON file; an error names the file, and the line and column if malformed."""
    import json

    from .errors import InputError

    path = Path(path)
    try:
        return json.loads(staged(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not {what}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text, not {what}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}, line {exc.lineno}, column {exc.colno}: not {what} "
                         f"({exc.msg})") from None


def read_input_bytes(path, what: str) -> bytes:
    """The bytes of an input file; a missing file, a folder or a read error is an
    :class:`~symcal.errors.InputError` naming the file and `what` it should be."""
    from .errors import InputError

    shown, path = Path(path), staged(path)
    if not path.exists():
        raise InputError(f"{shown}: no such {what}")
    if not path.is_file():
        raise InputError(f"{shown}: not a file (expected {what})")
    try:
        return path.read_bytes()
    except OSError as exc:
        raise InputError(f"{shown}: cannot read the {what} ({exc.strerror})") from None


def file_sha256(path) -> str | None:
    """SHA-256 of a file's bytes (hex), None if it cannot be read."""
    import hashlib

    try:
        with open(staged(path), "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError:
        return None

