"""A property test over the command line: hypothesis draws options and values for every
subcommand (numbers in the wrong unit, zero, negative, NaN, empty, huge, paths that exist,
paths that cannot be written). No run prints a traceback, exits outside {0, 1, 2, 130}, or
harms an existing file.

Subcommands run in-process (``main(argv)``, argparse's exit caught). The default profile
draws a few examples per subcommand (about a minute in all); ``--hypothesis-profile=fuzz``
(``conftest.py``) draws ten times as many::

    pytest tests/test_cli_property.py --hypothesis-profile=fuzz
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import shutil
import signal
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from symcal.cli.main import main

_TMP = Path(tempfile.mkdtemp(prefix="symcal-cli-property-"))
IN, OUT = _TMP / "in", _TMP / "out"

#: Values any option may get: wrong units, zero, negative, NaN, empty, huge, odd text,
#: and paths (an existing input, a folder, a folder that does not exist, an unwritable one).
NASTY = ["0", "-1", "-0.5", "nan", "inf", "-inf", "", " ", "1e12", "1e-9", "0.001", "0.05",
         "3.14", "25000", "abc", "1,2", "0,0,0", "1:2", "A~B:0.05", "1e999", "-0",
         "{in}/c.csv", "{in}", "{out}/", "{out}/no/such/x.csv", "/sys/x.csv", "{out}/fifo"]

#: ``{name: (argv, {option: its valid value or None for a flag}, examples)}``: a fast valid
#: run, the options hypothesis may change, and the examples of the default profile.
COMMANDS = {
    "simulate": (["simulate", "--model", "tx60", "--out", "{out}/c.csv", "--truth",
                  "{out}/t.json"],
                 {"--poses-per-sphere": "5", "--pairs": "2", "--spheres": "2", "--sigma": "0.02",
                  "--sigma-z": "0.05", "--standoffs": "150,200", "--seed": "0",
                  "--spacing": "50", "--deviations": "random", "--from-plan": "{in}/plan.csv"},
                 12),
    "solve": (["solve", "--model", "tx60", "--data", "{in}/c.csv", "--out", "{out}/r.json",
               "--quiet"],
              {"--sigma": "0.02", "--sigma-distance": "0.03", "--bound": "a2=-3:3",
               "--sigma-contact": "auto", "--max-sigma-factor": "3", "--model-out":
               "{out}/cal.toml", "--plot": "{out}/r.png", "--nongeometric": "none",
               "--sigma-spacing": "0.01", "--max-sigma-contact": "3"}, 12),
    "analyze": (["analyze", "--model", "tx60", "--data", "{in}/c.csv"],
                {"--sigma": "0.02", "--result": "{in}/r.json", "--json": "{out}/a.json",
                 "--sigma-contact": "0.2", "--sigma-spacing": "0.01"}, 10),
    "verify": (["verify", "--result", "{in}/r.json", "--truth", "{in}/t.json", "--moves", "3",
                "--n-poses", "2"],
               {"--moves": "3", "--n-poses": "2", "--box": "300,500,-250,250,-250,0",
                "--seed": "1", "--json": "{out}/v.json", "--plan-moves": "{out}/pm.csv",
                "--cycles": "1"}, 10),
    "compensate": (["compensate", "--model", "tx60", "--result", "{in}/r.json", "--targets",
                    "{in}/targets.csv", "--out", "{out}/j.csv"],
                   {"--reference": "0,30,100,0,50,0", "--branch": "nearest",
                    "--out": "{out}/j.csv", "--result": "{in}/r.json"}, 10),
    "compensate --table": (["compensate", "--model", "tx60", "--result", "{in}/r.json",
                            "--table"], {"--json": "{out}/tab.json", "--out": "{out}/tab.md"}, 6),
    "errormap": (["errormap", "--model", "tx60", "--result", "{in}/r.json", "--grid", "3"],
                 {"--grid": "3", "--seed": "0", "--truth": "{in}/t.json",
                  "--json": "{out}/e.json", "--uncertainty": None}, 8),
    "plan": (["plan", "--model", "tx60", "--spheres", "{in}/spheres.csv", "--out",
              "{out}/p.csv", "--n-poses", "20", "--pairs", "2", "--candidates", "6",
              "--pair-candidates", "10", "--random-draws", "0", "--quiet"],
             {"--n-poses": "20", "--pairs": "2", "--standoffs": "150,200", "--gauges": "100,200",
              "--max-tilt": "40", "--sigma": "0.02", "--min-wrist": "10", "--z-min": "-200",
              "--min-per-sphere": "5", "--sphere-grid": "300,500,-100,100,-150,100",
              "--n-spheres": "2"}, 4),
    "measure": (["measure", "--camera", "{in}/cam.yaml", "--diameter", "25.4", "{in}/i.png",
                 "--out", "{out}/m.csv"],
                {"--diameter": "25.4", "--standoff-range": "30:2000", "--max-std": "0.015",
                 "--poses": "{in}/c.csv"}, 8),
    "camera calibrate": (["camera", "calibrate", "--board", "chessboard:9x6:25", "{in}/i.png",
                          "--out", "{out}/cam.yaml"],
                         {"--board": "chessboard:9x6:25", "--out": "{out}/cam.yaml"}, 6),
    "split": (["split", "{in}/contact.csv", "--out-train", "{out}/tr.csv", "--out-test",
               "{out}/te.csv"], {"--train": "0.7", "--seed": "0", "--leave-out": "P1"}, 8),
    "evaluate": (["evaluate", "--model", "tx60", "--data", "{in}/contact.csv"],
                 {"--json": "{out}/ev.json", "--data": "{in}/contact.csv"}, 6),
    "report": (["report", "--result", "{in}/r.json", "--out", "{out}/rep.html"],
               {"--model": "tx60", "--data": "{in}/c.csv", "--out": "{out}/rep.html",
                "--verify": "{in}/t.json"}, 6),
    "demo": (["demo", "--out", "{out}/demo"], {"--out": "{out}/demo", "--seed": "0",
                                               "--report": "{out}/demo.html"}, 4),
    "example": (["example", "--out", "{out}/ex"], {"--out": "{out}/ex", "--seed": "0"}, 4),
}
#: Runs that would do their whole (slow) work on a valid draw: only values refused before
#: any work are drawn for them (paths that cannot be written, negative seeds, ...).
SLOW = {"--out": ["/sys/x", "{in}/c.csv", "{out}/fifo"],
        "--report": ["/sys/r.html", "{out}/no/such/r.html", "{out}/r.txt", "{in}/c.csv"],
        "--seed": ["-1", "nan", "", "1e12"]}


def _hashes(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def inputs(model, noisy_campaign, noisy_result):
    import cv2

    from symcal.measurements.campaign_csv import campaign_to_csv
    from symcal.sim.truth import truth_to_json
    from symcal.vision.camera import Camera, camera_to_file

    IN.mkdir(parents=True, exist_ok=True)
    c, truth = noisy_campaign
    rows = [i for i in range(c.n_rows) if c.kind[i] == "point"][:40] + \
        [i for i in range(c.n_rows) if c.kind[i] == "distance"][:8]
    campaign_to_csv(c.subset(rows), IN / "c.csv")
    noisy_result.to_json(IN / "r.json")
    truth_to_json(truth, IN / "t.json")
    camera_to_file(Camera.ideal(), IN / "cam.yaml")
    cv2.imwrite(str(IN / "i.png"), np.full((48, 64), 128, np.uint8))
    (IN / "targets.csv").write_text("x,y,z,rx,ry,rz\n400,0,-100,180,0,0\n420,-50,-80,180,10,30\n")
    (IN / "spheres.csv").write_text("name,x,y,z\nS1,420,-120,-150\nS2,420,120,-150\n"
                                    "S3,500,-60,-100\nS4,500,80,-120\n")
    assert main(["simulate", "--model", "tx60", "--kind", "contact", "--spheres", "2",
                 "--poses-per-sphere", "12", "--out", str(IN / "contact.csv"), "--truth",
                 str(IN / "contact_truth.json")]) == 0
    assert main(["verify", "--result", str(IN / "r.json"), "--plan-moves", str(IN / "plan.csv"),
                 "--moves", "2", "--n-poses", "1"]) == 0
    shutil.copytree(IN, _TMP / "pristine", dirs_exist_ok=True)
    return _hashes(IN)


def _outputs_named(argv) -> set:
    """The paths this command line names as its outputs (which it may replace)."""
    from symcal.cli.main import build_parser

    try:
        with contextlib.redirect_stderr(io.StringIO()):
            args = build_parser().parse_args(argv)
    except SystemExit:
        return set()
    roles = getattr(args, "files", None)
    if roles is None:
        return set()
    named = set()
    for dest in roles.outputs + roles.plots + roles.folders:
        v = getattr(args, dest, None)
        for x in (v if isinstance(v, (list, tuple)) else [v]):
            if x:
                named.add(str(Path(x).resolve()))
    return named


def _fill(text: str) -> str:
    return text.replace("{in}", str(IN)).replace("{out}", str(OUT))


def _argv(base, changes) -> list:
    argv = [_fill(a) for a in base]
    for flag, value in changes:
        argv += [flag] if value is None else [flag, _fill(value)]
    return argv


def _too_long(signum, frame):
    raise TimeoutError("a run took more than 120 s (a hang?)")


def _run(argv) -> tuple[int, str]:
    err = io.StringIO()
    old = signal.signal(signal.SIGALRM, _too_long)
    signal.alarm(120)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse: a bad choice, a missing value
                code = exc.code
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return code, err.getvalue()


def _good_outputs():
    """Fresh output folder with a good earlier output at every output name."""
    shutil.rmtree(OUT, ignore_errors=True)
    OUT.mkdir(parents=True)
    for name in ("c.csv", "t.json", "r.json", "cal.toml", "a.json", "v.json", "j.csv", "p.csv",
                 "m.csv", "tr.csv", "rep.html"):
        (OUT / name).write_text(f"an earlier good {name}\n")
    os.mkfifo(OUT / "fifo")  # not a file: never replaced
    return _hashes(OUT)


def _scale(n: int) -> int:
    return max(1, n * settings().max_examples // 100)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_no_command_line_harms_a_file_or_prints_a_traceback(name, inputs, monkeypatch):
    base, options, n = COMMANDS[name]
    slow = name in ("demo", "example")
    if slow:  # only values refused before any work: a valid draw would run it all
        change = st.sampled_from([f for f in options if f in SLOW]).flatmap(
            lambda f: st.tuples(st.just(f), st.sampled_from(SLOW[f])))
    else:
        change = st.tuples(st.sampled_from(sorted(options)),
                           st.sampled_from(NASTY + ["<valid>"]))
    cwd = _TMP / "cwd"  # relative outputs ("0", "-1") land here, not in the repository
    cwd.mkdir(exist_ok=True)
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("MPLBACKEND", "Agg")

    @settings(max_examples=_scale(n), deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow,
                                     HealthCheck.function_scoped_fixture])
    @given(st.lists(change, min_size=1, max_size=3, unique_by=lambda c: c[0]))
    def run(changes):
        changes = [(f, options[f] if v == "<valid>" else v) for f, v in changes]
        before = _good_outputs()
        argv = _argv(base, changes)
        code, err = _run(argv)
        assert code in (0, 1, 2, 130), (argv, code, err)
        assert "Traceback" not in err, (argv, err)
        now = _hashes(IN)
        changed = {k for k in set(now) | set(inputs) if now.get(k) != inputs.get(k)}
        named = _outputs_named(argv)  # a file named as an output may be replaced (exit 0, 1)
        assert all(code in (0, 1) and str((IN / k).resolve()) in named for k in changed), \
            ("an input changed", argv, changed)
        for k in changed:  # back to the inputs of the next example
            (IN / k).unlink(missing_ok=True)
            if (_TMP / "pristine" / k).exists():
                shutil.copy2(_TMP / "pristine" / k, IN / k)
        assert (OUT / "fifo").exists() and not (OUT / "fifo").is_file(), argv
        if code not in (0, 1):  # a refused or interrupted run touches no output
            assert _hashes(OUT) == before, ("an output changed", argv, err)
            assert err.strip(), argv
        if slow:
            assert code == 2, (argv, code, err)

    run()
