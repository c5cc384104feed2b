"""The ``symcal`` command: assembles the subcommands' parsers and runs one.

Exit status: 0 done (a solve: ``calibrated``), 1 a verdict other than
``calibrated`` (the result is still written, with it) or ``measure`` could not
measure some image, 2 a user error (one line on stderr, no traceback, no output
written), 130 interrupted (Ctrl-C; no output written). Every output goes to a
temporary file; all are renamed into place together at the end of the run.

A Ctrl-C is recorded from the first line of :func:`main` (the subcommands are imported
inside it, so one during their imports is an interrupt too), and checked before the outputs
are renamed: one that a library swallowed still stops the run with nothing written. Output
to a closed pipe (``symcal ... | head``) is dropped, and the run goes on to write its files.
"""

from __future__ import annotations

import argparse
import os
import sys

from .._interrupt import watch_interrupts

#: The command groups' modules, in the order of ``symcal --help``: the pipeline's.
GROUPS = ("solve", "analyze", "plan", "measure", "cell", "real", "verify", "use", "report",
          "demo")

DESCRIPTION = ("Kinematic calibration of robot arms: simulate or measure a campaign (camera on "
               "a sphere, gauge distances, a ball in sockets), solve for the link parameters "
               "with their standard deviations and a verdict, then verify, compensate or "
               "export. Lengths in mm, angles in degrees, everywhere.")
EPILOG = ("A first run: symcal demo --out symcal-demo. Every subcommand has --help, with an "
          "example. Exit status: 0 done (a solve: calibrated), 1 a verdict other than "
          "calibrated, 2 a user error (one line, nothing written), 130 interrupted (nothing "
          "written).")

# -- parser ------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    import importlib

    from ._common import _finish_help

    p = argparse.ArgumentParser(prog="symcal", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("--version", action="version", version="symcal 0.1.0")
    sub = p.add_subparsers(dest="command", required=True)

    for group in GROUPS:
        importlib.import_module(f"{__package__}.{group}").add_parsers(sub)
    _finish_help(p)
    return p


def main(argv=None, process: bool = False) -> int:
    """The ``symcal`` command on `argv` (default: ``sys.argv[1:]``); returns its exit status.
    `process`: this call is the whole program (the console script, ``python -m symcal``),
    so that a Ctrl-C after a run's outputs were written leaves them and its status alone."""
    with watch_interrupts(process) as watch, _pipe_safe_stdout():
        try:
            return _run(argv, watch)
        except KeyboardInterrupt:
            pass
        except Exception:  # e.g. a native library's SystemError, after a Ctrl-C
            if not watch.hits:
                raise
        print("symcal: interrupted", file=sys.stderr)
        return 130


def _run(argv, watch) -> int:
    from .._io import output_batch
    from ..errors import SymcalError
    from ..measurements.units import check_cli_units
    from ._common import EXIT_INPUT
    from ._paths import check_files

    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = ["symcal", *(sys.argv[1:] if argv is None else argv)]  # for provenance
    try:
        check_files(args, getattr(args, "files", None))
        check_cli_units(args)
        with output_batch():  # every output renamed into place together, at the end
            code = args.func(args)
            watch.check()  # a Ctrl-C that something swallowed: nothing is written
            watch.done = True  # the outputs are committed now: a Ctrl-C no longer stops it
            return code
    except SymcalError as exc:
        watch.check()
        print(f"symcal: error: {exc}", file=sys.stderr)
        return EXIT_INPUT


def entry() -> int:
    """The console script ``symcal``: :func:`main` as the whole program."""
    return main(process=True)


class _PipeSafe:
    """``sys.stdout`` whose writes to a closed pipe are dropped (the stream then goes to
    os.devnull, so that the interpreter's last flush does not fail either)."""

    def __init__(self, stream):
        self._stream, self._gone = stream, False

    def write(self, text):
        return self._guard(self._stream.write, text) if not self._gone else len(text)

    def flush(self):
        if not self._gone:
            self._guard(self._stream.flush)

    def _guard(self, call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            self._gone = True
            try:
                os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())
            except (OSError, ValueError, AttributeError):  # not a file descriptor
                pass
            return len(args[0]) if args else None

    def __getattr__(self, name):
        return getattr(self._stream, name)


class _pipe_safe_stdout:
    def __enter__(self):
        self._saved = sys.stdout
        sys.stdout = _PipeSafe(self._saved)

    def __exit__(self, *exc):
        sys.stdout.flush()
        sys.stdout = self._saved


if __name__ == "__main__":
    sys.exit(main())
