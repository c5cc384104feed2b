"""Ctrl-C at any moment, inside IPOPT included: ``symcal: interrupted``, exit 130, and every
existing output left as it was."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from symcal.cli.main import main

ROOT = Path(__file__).resolve().parents[1]

#: Runs the CLI with IPOPT held in its iterations (tolerances it cannot reach), and a marker
#: file written when the first IPOPT call starts: a Ctrl-C after it lands inside IPOPT.
HARNESS = """
import signal, sys, pathlib
signal.signal(signal.SIGINT, signal.default_int_handler)  # as at a terminal
marker = pathlib.Path(sys.argv[1])
import symcal.fit.options as O
O.DEFAULT_IPOPT.update({"tol": 1e-30, "acceptable_iter": 0, "max_iter": 10**7})
import casadi as ca
_nlpsol = ca.nlpsol
class Marked:
    def __init__(self, f): self.f = f
    def __call__(self, *a, **k):
        marker.write_text("in ipopt")
        return self.f(*a, **k)
    def __getattr__(self, n): return getattr(self.f, n)
ca.nlpsol = lambda *a, **k: Marked(_nlpsol(*a, **k))
from symcal.cli.main import main
sys.exit(main(sys.argv[2:]))
"""


def _interrupted(tmp_path, harness, args, wait, settle):
    """Run ``symcal ARGS`` under `harness` (which touches a marker when the solver starts),
    send SIGINT `settle` s after the marker (the solver would iterate for minutes):
    ``(process, stderr, seconds from the signal to the exit)``."""
    marker = tmp_path / "marker"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-c", harness, str(marker), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    try:
        t0 = time.monotonic()
        while not marker.exists():
            assert proc.poll() is None and time.monotonic() - t0 < wait, proc.communicate()
            time.sleep(0.05)
        time.sleep(settle)
        t_int = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        return proc, err, time.monotonic() - t_int
    finally:
        if proc.poll() is None:
            proc.kill()


def test_ctrl_c_inside_ipopt_is_an_interrupt(tmp_path, noisy_campaign):
    from symcal.measurements.campaign_csv import campaign_to_csv

    campaign_to_csv(noisy_campaign[0], tmp_path / "c.csv")
    out, cal, plot = tmp_path / "r.json", tmp_path / "cal.toml", tmp_path / "r.png"
    for p in (out, cal, plot):
        p.write_text(f"the good {p.name}")
    args = ["solve", "--model", "tx60", "--data", str(tmp_path / "c.csv"), "--out", str(out),
            "--model-out", str(cal), "--plot", str(plot), "--quiet"]
    proc, err, stopped_s = _interrupted(tmp_path, HARNESS, args, wait=60, settle=0.3)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "symcal: interrupted", err
    assert "Traceback" not in err and "not converged" not in err, err
    assert stopped_s < 5.0  # it stops, not after the rest of the pipeline
    for p in (out, cal, plot):
        assert p.read_text() == f"the good {p.name}"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["c.csv", "cal.toml", "marker",
                                                          "r.json", "r.png"]


def test_an_interrupt_recorded_where_a_library_swallows_it():
    from symcal._interrupt import interrupt_recorded

    def swallowing():  # what CasADi's IPOPT interface does with Ctrl-C
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            return "stopped early"

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("SIGINT is not Python's default here")
    assert swallowing() == "stopped early"  # without the guard: lost
    with pytest.raises(KeyboardInterrupt):
        with interrupt_recorded():
            swallowing()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


#: Runs ``symcal plan`` with Clarabel failing (so the polish falls back to SCS), a short
#: first-order relaxation, and SCS held in its iterations (tolerances it cannot reach),
#: writing a marker when SCS starts: a
#: Ctrl-C after it lands inside SCS, which catches SIGINT itself.
SCS_HARNESS = """
import signal, sys, pathlib
signal.signal(signal.SIGINT, signal.default_int_handler)  # as at a terminal
marker = pathlib.Path(sys.argv[1])
from cvxpy.error import SolverError
from cvxpy.reductions.solvers.conic_solvers import clarabel_conif, scs_conif
def failing(self, *a, **k):
    raise SolverError("Clarabel made to fail")
clarabel_conif.CLARABEL.solve_via_data = failing
_scs = scs_conif.SCS.solve_via_data
def held(self, data, warm_start, verbose, solver_opts, *a, **k):
    marker.write_text("in scs")
    opts = {**solver_opts, "eps_abs": 1e-14, "eps_rel": 1e-14, "max_iters": 10**8}
    return _scs(self, data, warm_start, verbose, opts, *a, **k)
scs_conif.SCS.solve_via_data = held
import symcal.planning.design as D
_relax = D.relax
D.relax = lambda *a, **k: _relax(*a, **{**k, "iters": 3})  # to the polish at once
from symcal.cli.main import main
sys.exit(main(sys.argv[2:]))
"""


def test_ctrl_c_inside_scs_is_an_interrupt(tmp_path):
    """SCS (plan's fallback after Clarabel) replaces the SIGINT handler while it runs and
    returns 'interrupted', which cvxpy reports as a solver error; it must still be exit 130
    with the existing plan untouched."""
    (tmp_path / "s.csv").write_text("name,x,y,z\nS1,420,-200,-200\nS2,420,200,-200\n"
                                    "S3,500,0,-100\nS4,350,0,-300\n")
    out, rep = tmp_path / "plan.csv", tmp_path / "plan.json"
    for p in (out, rep):
        p.write_text(f"the good {p.name}")
    args = ["plan", "--model", "tx60", "--spheres", str(tmp_path / "s.csv"), "--n-poses", "20",
            "--pairs", "2", "--out", str(out), "--report", str(rep), "--candidates", "6",
            "--pair-candidates", "10", "--random-draws", "1"]
    proc, err, stopped_s = _interrupted(tmp_path, SCS_HARNESS, args, wait=120, settle=0.5)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "symcal: interrupted", err
    assert "Traceback" not in err and "SCS failed" not in err, err
    assert stopped_s < 5.0
    for p in (out, rep):
        assert p.read_text() == f"the good {p.name}"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["marker", "plan.csv", "plan.json",
                                                          "s.csv"]


def _command_parser(func):
    """A ``symcal`` parser with one command, ``x OUT``, run by `func(args)`."""
    import argparse

    p = argparse.ArgumentParser(prog="symcal")
    sub = p.add_subparsers(dest="command", required=True)
    x = sub.add_parser("x")
    x.add_argument("out")
    x.set_defaults(func=func)
    return p


@pytest.mark.parametrize("swallowed_as", ["caught", "SystemError"])
def test_a_ctrl_c_that_a_library_swallows_writes_nothing(tmp_path, monkeypatch, capsys,
                                                         swallowed_as):
    """An import that catches every exception (yourdfpy's), a native call that turns the
    KeyboardInterrupt into a SystemError (CasADi's outside a solve): the run is still
    interrupted, exit 130, and the existing output is as it was."""
    import symcal.cli.main as cli
    from symcal._io import atomic_write

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("SIGINT is not Python's default here")
    out = tmp_path / "good.json"
    out.write_text("good")

    def command(args):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            if swallowed_as == "SystemError":
                raise SystemError("returned a result with an exception set") from None
        with atomic_write(args.out) as fh:  # the run goes on as if nothing came
            fh.write("overwritten")
        return 0

    monkeypatch.setattr(cli, "build_parser", lambda: _command_parser(command))
    assert cli.main(["x", str(out)]) == 130
    assert out.read_text() == "good"
    assert capsys.readouterr().err.strip() == "symcal: interrupted"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_an_error_without_a_ctrl_c_is_not_an_interrupt(tmp_path, monkeypatch):
    import symcal.cli.main as cli

    def command(args):
        raise SystemError("a bug")

    monkeypatch.setattr(cli, "build_parser", lambda: _command_parser(command))
    with pytest.raises(SystemError, match="a bug"):
        cli.main(["x", str(tmp_path / "o")])


def test_output_to_a_closed_pipe_still_writes_the_files(tmp_path):
    """``symcal ... | head``: the printing stops, the run goes on and writes its outputs,
    and the exit status is the run's."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "symcal", "simulate", "--model", "tx60",
                             "--out", "c.csv", "--truth", "t.json", "--seed", "0"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)
    proc.stdout.close()  # the reader is gone before the first line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert (tmp_path / "c.csv").stat().st_size > 1000 and (tmp_path / "t.json").exists()


_AFTER_COMMIT = """
import atexit, os, signal, sys
from symcal import _io
commit = _io._Batch.commit
def late(self):  # a Ctrl-C just after the outputs were renamed into place
    commit(self)
    os.kill(os.getpid(), signal.SIGINT)
_io._Batch.commit = late
atexit.register(lambda: os.kill(os.getpid(), signal.SIGINT))  # and one while Python exits
from symcal.cli.main import main
raise SystemExit(main(sys.argv[1:], process=True))
"""


def test_a_ctrl_c_after_the_outputs_are_written_keeps_the_runs_status(tmp_path):
    """A Ctrl-C that comes once the outputs are renamed into place, or while the interpreter
    exits, cannot undo them: the run's own status (0), no 'interrupted', the files there
    (it was exit 130 with the files replaced: 130 must mean nothing was written)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.run([sys.executable, "-c", _AFTER_COMMIT, "simulate", "--model", "tx60",
                           "--out", "c.csv", "--truth", "t.json", "--seed", "0"],
                          cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "interrupted" not in proc.stderr and "wrote" in proc.stdout
    assert (tmp_path / "c.csv").stat().st_size > 1000 and (tmp_path / "t.json").exists()
