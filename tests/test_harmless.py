"""No command harms a file: an output equal to an input or to another output, a missing
output folder or a plot format matplotlib lacks is one line, exit 2, every file untouched."""

import hashlib

import pytest

from symcal._io import check_writable
from symcal.cli._paths import plot_formats
from symcal.cli.main import main

# Each command: argv with IN/IN2 (existing inputs), OUT/OUT2 (outputs), PLOT (a figure).
COMMANDS = {
    "simulate": ["simulate", "--model", "tx60", "--from-plan", "IN", "--out", "OUT",
                 "--truth", "OUT2"],
    "solve": ["solve", "--model", "tx60", "--data", "IN", "--out", "OUT", "--model-out", "OUT2",
              "--plot", "PLOT"],
    "verify": ["verify", "--result", "IN", "--truth", "IN2", "--json", "OUT", "--plot", "PLOT"],
    "verify --plan-moves": ["verify", "--result", "IN", "--plan-moves", "OUT"],
    "analyze": ["analyze", "--model", "tx60", "--data", "IN", "--result", "IN2", "--json", "OUT",
                "--plot", "PLOT"],
    "measure": ["measure", "--camera", "IN", "--diameter", "25.4", "IN2", "--out", "OUT"],
    "camera calibrate": ["camera", "calibrate", "--board", "chessboard:9x6:25", "IN", "IN2",
                         "--out", "OUT"],
    "urdf import": ["urdf", "import", "IN", "--tip", "ball_link", "--out", "OUT"],
    "urdf export": ["urdf", "export", "--model", "IN", "--urdf", "IN2", "--out", "OUT"],
    "urdf expand": ["urdf", "expand", "IN", "--out", "OUT"],
    "import mukca": ["import", "mukca", "IN", "--out", "OUT"],
    "import motive": ["import", "motive", "--take", "IN", "--poses", "IN2", "--out", "OUT"],
    "split": ["split", "IN", "--out-train", "OUT", "--out-test", "OUT2"],
    "evaluate": ["evaluate", "--model", "IN", "--data", "IN2", "--json", "OUT"],
    "plan": ["plan", "--model", "tx60", "--spheres", "IN", "--out", "OUT", "--report", "OUT2",
             "--plot", "PLOT"],
    "plan --choose-from": ["plan", "--model", "tx60", "--choose-from", "IN", "--rows", "20",
                           "--out", "OUT", "--report", "OUT2", "--plot", "PLOT"],
    "compensate": ["compensate", "--model", "tx60", "--result", "IN", "--targets", "IN2",
                   "--out", "OUT"],
    "compensate --table": ["compensate", "--model", "tx60", "--result", "IN", "--table",
                           "--json", "OUT"],
    "errormap": ["errormap", "--model", "tx60", "--result", "IN", "--truth", "IN2", "--json", "OUT",
                 "--plot", "PLOT"],
}


def _argv(template, tmp_path, **swap):
    names = {"IN": "in.csv", "IN2": "in2.json", "OUT": "out.csv", "OUT2": "out2.json",
             "PLOT": "fig.png", **swap}
    return [str(tmp_path / names[a]) + "/" * names[a].endswith("/") if a in names else a
            for a in template]


def _hashes(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _cases():
    for name, t in COMMANDS.items():
        yield name, "output = input", {"OUT": "in.csv"}
        if "OUT2" in t:
            yield name, "output = output", {"OUT2": "out.csv"}
        elif "PLOT" in t:
            yield name, "output = output", {"PLOT": "out.png", "OUT": "out.png"}
        yield name, "missing folder", {"OUT": "no/such/folder/out.csv"}
        yield name, "unwritable folder", {"OUT": "/sys/out.csv"}  # even root cannot
        yield name, "named like a folder", {"OUT": "results/"}
        if "PLOT" in t:
            yield name, "bad plot extension", {"PLOT": "fig.txt"}


@pytest.mark.parametrize("command, case, swap", list(_cases()),
                         ids=[f"{c}: {k}" for c, k, _ in _cases()])
def test_no_command_harms_a_file(tmp_path, capsys, command, case, swap):
    (tmp_path / "in.csv").write_text("kind,group\n")   # inputs that must survive
    (tmp_path / "in2.json").write_text("{}\n")
    (tmp_path / "out.csv").write_text("an earlier good output\n")
    before = _hashes(tmp_path)
    if case == "unwritable folder" and check_writable("/sys") is None:
        pytest.skip("/sys is writable here")
    code = main(_argv(COMMANDS[command], tmp_path, **swap))
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (command, case, err)
    assert len(err) == 1 and err[0].startswith("symcal: error: ") and "Traceback" not in err[0]
    assert _hashes(tmp_path) == before, "a file was changed, created or removed"


def test_demo_refuses_a_file_as_its_folder(tmp_path, capsys):
    (tmp_path / "x").write_text("keep")
    assert main(["demo", "--out", str(tmp_path / "x")]) == 2
    assert (tmp_path / "x").read_text() == "keep"
    assert "not a folder" in capsys.readouterr().err


def test_plot_formats_are_those_matplotlib_writes():
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    supported = set(Figure().canvas.get_supported_filetypes())
    assert plot_formats() == supported


def _subparsers(parser, prefix=""):
    import argparse

    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                yield f"{prefix} {name}".strip(), sp
                yield from _subparsers(sp, f"{prefix} {name}")


def test_every_subcommand_and_option_has_help():
    """A one-line description, an example, and help text on every option."""
    from symcal.cli.main import build_parser

    missing = []
    for name, sp in _subparsers(build_parser()):
        if not sp.description:
            missing.append(f"{name}: no description")
        if not (sp.epilog or "").startswith("example: symcal "):
            missing.append(f"{name}: no example")
        for a in sp._actions:
            if a.dest != "help" and not a.help:
                missing.append(f"{name} {a.option_strings or a.dest}: no help")
        sp.format_help()  # every %(default)s expands
    assert not missing, missing
