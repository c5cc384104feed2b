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
