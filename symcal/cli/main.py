"""The ``symcal`` command: thin wrappers that parse arguments and call the library.

Exit status: 0 on success, 1 when a solve did not converge (its result is
still written, with ``success: false``) or when ``measure`` could not measure
some image (the others are still written), 2 for bad input (one line on
stderr, no traceback, no output written).
"""

from __future__ import annotations

import argparse
import sys

from ..errors import SymcalError
from ..measurements.units import check_cli_units
from . import analyze, cell, demo, measure, plan, real, report, solve, use, verify
from ._common import EXIT_INPUT, EXIT_OK, _finish_help
from ._paths import check_files

#: The command groups, in the order of ``symcal --help``: the pipeline's.
GROUPS = (solve, analyze, plan, measure, cell, real, verify, use, report, demo)


# -- parser ------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="symcal", description=__doc__.split("\n")[0])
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
