"""The ``symcal`` command: assembles the subcommands' parsers and runs one.

Exit status: 0 done (a solve: ``calibrated``), 1 a verdict other than
``calibrated`` (the result is still written, with it) or ``measure`` could not
measure some image, 2 a user error (one line on stderr, no traceback, no output
written), 130 interrupted (Ctrl-C; no output written). Every output goes to a
temporary file; all are renamed into place together at the end of the run.
"""

from __future__ import annotations

import argparse
import sys

from .._io import output_batch
from ..errors import SymcalError
from ..measurements.units import check_cli_units
from . import analyze, cell, demo, measure, plan, real, report, solve, use, verify
from ._common import EXIT_INPUT, EXIT_OK, _finish_help
from ._paths import check_files

DESCRIPTION = ("Kinematic calibration of robot arms: simulate or measure a campaign (camera on "
               "a sphere, gauge distances, a ball in sockets), solve for the link parameters "
               "with their standard deviations and a verdict, then verify, compensate or "
               "export. Lengths in mm, angles in degrees, everywhere.")
EPILOG = ("A first run: symcal demo --out symcal-demo. Every subcommand has --help, with an "
          "example. Exit status: 0 done (a solve: calibrated), 1 a verdict other than "
          "calibrated, 2 a user error (one line, nothing written), 130 interrupted (nothing "
          "written).")

#: The command groups, in the order of ``symcal --help``: the pipeline's.
GROUPS = (solve, analyze, plan, measure, cell, real, verify, use, report, demo)


# -- parser ------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="symcal", description=DESCRIPTION, epilog=EPILOG)
    p.add_argument("--version", action="version", version="symcal 0.1.0")
    sub = p.add_subparsers(dest="command", required=True)

    for group in GROUPS:
        group.add_parsers(sub)
    _finish_help(p)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = ["symcal", *(sys.argv[1:] if argv is None else argv)]  # for provenance
    try:
        check_files(args, getattr(args, "files", None))
        check_cli_units(args)
        with output_batch():  # every output renamed into place together, at the end
            return args.func(args)
    except SymcalError as exc:
        print(f"symcal: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:  # e.g. `symcal analyze ... | head`
        sys.stderr.close()
        return EXIT_OK
    except KeyboardInterrupt:
        print("symcal: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
