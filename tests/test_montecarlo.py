"""The Monte-Carlo runner: results independent of processes, order, resume and cluster."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from symcal.errors import InputError
from symcal.sim.montecarlo import NoiseStudy, read_results, run
from symcal.sim.simulate import SimulationSettings

STUDY = NoiseStudy("tx60", SimulationSettings(poses_per_sphere=12, n_pairs=4, seed=2),
                   sigmas=(0.01, 0.02))
STUDIES = Path(__file__).resolve().parents[1] / "studies"


@pytest.fixture(scope="module")
def serial():
    return run(STUDY, 6, seed=5, progress=False)


def test_draws_are_real_solves(serial):
    assert len(serial) == 6
    errs = [abs(e) for d in serial for e in d["0.02"]["error"]]
    assert all(d["0.02"]["verdict"] == "calibrated" for d in serial)
    # combined point + distance at 0.02 mm: errors at the noise level, not zero
    assert 1e-6 < max(errs) < 0.5
    assert serial[0] != serial[1]


def test_resume_equals_the_uninterrupted_run(tmp_path, serial):
    path = tmp_path / "r.jsonl"
    first = run(STUDY, 3, seed=5, results=path, progress=False)  # "interrupted" after 3
    assert first == serial[:3]
    with open(path, "a") as fh:  # a draw torn while being written
        fh.write('{"draw": 3, "result": {"0.01": {"err')
    with pytest.raises(InputError, match="exists: pass --resume"):
        run(STUDY, 6, seed=5, results=path, progress=False)
    with pytest.raises(InputError, match="cannot be resumed"):
        run(STUDY, 6, seed=6, results=path, resume=True, progress=False)
    resumed = run(STUDY, 6, seed=5, results=path, resume=True, progress=False)
    assert resumed == serial
    header, done = read_results(path)
    assert header["seed"] == 5 and sorted(done) == list(range(6))


def test_processes_give_the_same_draws(serial):
    assert run(STUDY, 6, seed=5, n_jobs=2, progress=False) == serial


def test_dask_local_cluster_gives_the_same_draws(serial):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        assert run(STUDY, 6, seed=5, scheduler=cluster.scheduler_address,
                   progress=False) == serial


def test_a_killed_study_resumes_to_the_same_figures(tmp_path):
    """The real thing: SIGKILL the Fig. 10/12 study mid-run, resume it, compare with a clean run."""
    cmd = [sys.executable, str(STUDIES / "fig10_fig12_noise.py"), "--draws", "12", "--seed", "3"]
    out_a, out_b = tmp_path / "a", tmp_path / "b"
    proc = subprocess.Popen(cmd + ["--out", str(out_a)], cwd=STUDIES,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    part = out_a / "fig10_fig12_noise.point.jsonl"
    t0 = time.time()
    while time.time() - t0 < 120:
        if part.exists() and len(part.read_text().splitlines()) >= 4:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_before = len(part.read_text().splitlines()) - 1
    assert 3 <= n_before < 12
    subprocess.run(cmd + ["--out", str(out_a), "--resume"], cwd=STUDIES, check=True,
                   capture_output=True)
    subprocess.run(cmd + ["--out", str(out_b)], cwd=STUDIES, check=True, capture_output=True)
    a = json.loads((out_a / "fig10_fig12_noise.json").read_text())
    b = json.loads((out_b / "fig10_fig12_noise.json").read_text())
    assert a == b
    for tag in ("point", "combined"):
        ha, da = read_results(out_a / f"fig10_fig12_noise.{tag}.jsonl")
        hb, db = read_results(out_b / f"fig10_fig12_noise.{tag}.jsonl")
        assert da == db and len(da) == 12
