"""Every shell block of README.md, of the tutorials (docs/tutorials/) and of docs/real_robot.md
runs, in order, in an empty folder outside the repository, with the installed ``symcal``: each
command's exit status is the one the text says (0 unless its comment says ``exit N``), and the
files it names are written. A how-to page that continues a tutorial runs after it, in its
folder (``CHAINS``); ```console blocks are not run."""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MUKCA = Path(os.environ.get("SYMCAL_MUKCA") or ROOT.parent / "shared" / "data" / "mukca")
#: Options whose value is a file (or, for ``example``/``demo``, a folder) the command writes.
OUTPUT_FLAGS = {"--out", "--truth", "--json", "--plot", "--model-out", "--report", "--out-train",
                "--out-test", "--plan-moves"}


def shell_commands(path: Path) -> list:
    """``(line number, command, expected exit)`` of every ```bash block but README's set-up."""
    text = path.read_text(encoding="utf-8")
    out = []
    for m in re.finditer(r"```bash\n(.*?)```", text, re.S):
        body = m.group(1)
        first = text[: m.start()].count("\n") + 2
        if body.startswith("pip install"):
            continue  # README's two set-up commands: CI runs them itself
        joined, start = "", None
        for k, line in enumerate(body.splitlines()):
            if not joined and (not line.strip() or line.lstrip().startswith("#")):
                continue
            start = first + k if not joined else start
            joined += line[:-1] + " " if line.endswith("\\") else line
            if line.endswith("\\"):
                continue
            cmd, _, comment = joined.partition("  #")
            code = re.search(r"\bexit (\d+)", comment)
            out.append((start, cmd.strip(), int(code.group(1)) if code else 0))
            joined = ""
    return out


def written_files(cmd: str) -> list:
    words = shlex.split(cmd) if "$" not in cmd else cmd.split()
    return [words[i + 1] for i, w in enumerate(words[:-1]) if w in OUTPUT_FLAGS]


def run_document(path: Path, folder: Path):
    commands = shell_commands(path)
    assert commands, f"no shell block in {path.name}"
    script = ["cd " + shlex.quote(str(folder))]
    for n, (line, cmd, _) in enumerate(commands):
        # braces: a command's own redirection (printf ... > file) stays its own
        script += ["{ " + cmd + "\n} > /dev/null 2> " + shlex.quote(str(folder / f".err{n}")),
                   f'echo "__rc__ {n} $?"']
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep
               + os.environ.get("PATH", ""), SYMCAL_MUKCA=str(MUKCA), MPLBACKEND="Agg")
    proc = subprocess.run(["bash", "-c", "\n".join(script)], capture_output=True, text=True,
                          env=env, timeout=1800)
    codes = {int(n): int(rc) for n, rc in re.findall(r"__rc__ (\d+) (\d+)", proc.stdout)}
    for n, (line, cmd, expected) in enumerate(commands):
        err = (folder / f".err{n}").read_text() if (folder / f".err{n}").exists() else ""
        assert codes.get(n) == expected, (f"{path.name} line {line}: `{cmd}` exited "
                                          f"{codes.get(n)}, the text says {expected}:\n{err}")
        if expected == 0:
            for f in written_files(cmd):
                assert (folder / f).exists(), f"{path.name} line {line}: `{cmd}` did not write {f}"
    return commands


#: Pages run one after another in one empty folder, and the fewest commands each must have:
#: every tutorial starts a chain; the how-to pages that continue it follow.
CHAINS = {
    "readme": [("README.md", 4)],
    "tx60": [("docs/tutorials/simulated_tx60.md", 7), ("docs/howto/compensate.md", 5),
             ("docs/howto/choose_poses.md", 6)],
    "panda": [("docs/tutorials/real_panda.md", 13), ("docs/howto/choose_rows.md", 8)],
    "camera": [("docs/tutorials/camera_cell.md", 7)],
    "real_cell": [("docs/real_robot.md", 5)],
}


#: Pages whose shell blocks a test of their own runs, as written, in an empty folder.
OWN_RUNNER = {"docs/howto/camera_cell.md": "tests/test_camera_cell_guide.py",
              "docs/howto/tracker.md": "tests/test_tracker_doc.py"}


@pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")
@pytest.mark.parametrize("chain", sorted(CHAINS))
def test_every_shell_block_runs(tmp_path, chain):
    for doc, at_least in CHAINS[chain]:
        commands = run_document(ROOT / doc, tmp_path)
        assert len(commands) >= at_least, doc


def test_every_page_with_shell_blocks_is_run():
    """A tutorial, or any page with a ```bash block, is in a chain (else its blocks would go
    untested); other pages fence their commands as ```console."""
    chained = {doc for pages in CHAINS.values() for doc, _ in pages} | set(OWN_RUNNER)
    assert all((ROOT / t).is_file() for t in OWN_RUNNER.values())
    pages = [p for p in (ROOT / "docs").rglob("*.md") if "_build" not in p.parts]
    with_blocks = {str(p.relative_to(ROOT)) for p in pages if shell_commands(p)}
    tutorials = {str(p.relative_to(ROOT)) for p in (ROOT / "docs" / "tutorials").glob("*.md")}
    assert tutorials and tutorials <= chained
    assert with_blocks <= chained, sorted(with_blocks - chained)


def test_the_parser_reads_continuations_and_expected_codes(tmp_path):
    doc = tmp_path / "d.md"
    doc.write_text("```bash\n# comment\nsymcal a --out x.json \\\n    --plot y.png\n"
                   "symcal b   # exit 2 until later\n```\n")
    assert shell_commands(doc) == [(3, "symcal a --out x.json      --plot y.png", 0),
                                   (5, "symcal b", 2)]
    assert written_files("symcal a --out x.json --plot y.png") == ["x.json", "y.png"]
