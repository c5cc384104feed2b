"""One runner for every study that draws noise: processes, resumable results, dask when asked.

A study is an object with two methods, picklable so that workers can receive
it:

- ``setup() -> state``: the expensive part (simulate the poses, build the
  ``Identification``). Each worker process calls it once and keeps the state
  for every draw it runs.
- ``draw(state, k, rng) -> dict``: one draw. ``rng`` is
  ``numpy.random.default_rng([seed, k])``: it depends on the seed and the draw
  index only, so a draw gives the same result in any process, in any order,
  and after a resume.

Results go to a JSON-lines file as each draw finishes (the first line
records the study and the seed). ``resume=True`` reads it, keeps the draws
already there and runs only the others; an interrupted study therefore
loses at most the draws in flight.

``run(study, n, seed, ...)`` returns the results ordered by draw index.
"""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["run", "read_results", "draw_rng", "NoiseStudy"]

_STATE: dict = {}  # per worker process: study key -> state


def draw_rng(seed: int, k: int) -> np.random.Generator:
    """The generator of draw `k`: independent of the process and the order."""
    return np.random.default_rng([int(seed), int(k)])


def _key(study) -> str:
    import hashlib
    return hashlib.sha1(pickle.dumps(study)).hexdigest()


def _one(study, key, seed, k):
    """Run draw k in this process, building the study's state once per process."""
    state = _STATE.get(key)
    if state is None:
        _STATE.clear()
        state = _STATE[key] = study.setup()
    return k, _plain(study.draw(state, k, draw_rng(seed, k)))


def _plain(x):
    """JSON-ready copy (numpy scalars and arrays to Python)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def _header(study, seed) -> dict:
    describe = getattr(study, "describe", None)
    return {"study": type(study).__name__, "seed": int(seed),
            "settings": _plain(describe() if describe else {})}


def read_results(path) -> tuple[dict, dict]:
    """``(header, {draw: result})`` of a results file; a torn last line is ignored."""
    path = Path(path)
    lines = path.read_text().splitlines()
    if not lines:
        raise InputError(f"{path}: empty results file")
    try:
        header = json.loads(lines[0])
    except json.JSONDecodeError:
        raise InputError(f"{path}, line 1: not a symcal Monte-Carlo results file") from None
    if not isinstance(header, dict) or "study" not in header:
        raise InputError(f"{path}, line 1: not a symcal Monte-Carlo results file")
    done = {}
    for i, line in enumerate(lines[1:], start=2):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if i == len(lines):  # interrupted while writing the last draw
                break
            raise InputError(f"{path}, line {i}: malformed result line") from None
        done[int(rec["draw"])] = rec["result"]
    return header, done


def run(study, n_draws: int, seed: int = 0, results=None, resume: bool = False,
        n_jobs: int = 1, scheduler: str | None = None, progress: bool = True,
        desc: str | None = None) -> list:
    """Run draws ``0 .. n_draws-1`` of `study` and return their results in draw order.

    Parameters
    ----------
    results : path, optional
        JSON-lines file each draw is appended to as it finishes. Without
        `resume` an existing file is an error (nothing is overwritten).
    resume : bool
        Keep the draws already in `results` (same study, settings and seed)
        and run the missing ones.
    n_jobs : int
        joblib processes (1: in this process, no pool; -1: every core).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a ``dask.distributed`` scheduler, or a
        ``distributed.Client``: the draws run on that cluster instead.
    desc : str, optional
        The progress bar's label.
    """
    if n_draws < 0:
        raise InputError(f"the number of draws must be >= 0, got {n_draws}")
    header = _header(study, seed)
    done: dict = {}
    fh = None
    if results is not None:
        results = Path(results)
        if results.exists():
            if not resume:
                raise InputError(f"{results} exists: pass --resume to continue it, or choose "
                                 "another results file")
            old, done = read_results(results)
            if {k: old.get(k) for k in header} != header:
                raise InputError(f"{results} was written by {old.get('study')} with seed "
                                 f"{old.get('seed')} and other settings; it cannot be resumed "
                                 "with these")
            done = {k: v for k, v in done.items() if k < n_draws}
            _truncate_torn_line(results)
            fh = open(results, "a")
        else:
            results.parent.mkdir(parents=True, exist_ok=True)
            fh = open(results, "w")
            fh.write(json.dumps(header) + "\n")
            fh.flush()
    todo = [k for k in range(n_draws) if k not in done]
    out = dict(done)
    bar = None
    if progress and todo:
        from tqdm import tqdm
        bar = tqdm(total=n_draws, initial=n_draws - len(todo), desc=desc or header["study"],
                   leave=False)
    try:
        for k, res in _execute(study, seed, todo, n_jobs, scheduler):
            out[k] = res
            if fh is not None:
                fh.write(json.dumps({"draw": k, "result": res}) + "\n")
                fh.flush()
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if fh is not None:
            fh.close()
    return [out[k] for k in range(n_draws)]


def _truncate_torn_line(path: Path) -> None:
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def _execute(study, seed, todo, n_jobs, scheduler):
    """Yield ``(k, result)`` as draws finish."""
    if not todo:
        return
    key = _key(study)
    if scheduler is not None:
        yield from _dask(study, key, seed, todo, scheduler)
        return
    if n_jobs == 1:
        for k in todo:
            yield _one(study, key, seed, k)
        return
    from joblib import Parallel, delayed
    if n_jobs == -1:
        n_jobs = os.cpu_count() or 1
    par = Parallel(n_jobs=n_jobs, backend="loky", return_as="generator_unordered",
                   batch_size=1)
    yield from par(delayed(_one)(study, key, seed, k) for k in todo)


def _dask(study, key, seed, todo, scheduler):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs dask.distributed: pip install 'symcal[dask]'") from None
    own = not hasattr(scheduler, "submit")
    client = Client(scheduler) if own else scheduler
    try:
        futures = [client.submit(_one, study, key, seed, k, pure=False) for k in todo]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        if own:
            client.close()


class NoiseStudy:
    """Identification error under measurement noise on fixed simulated poses.

    Each draw measures the same noise-free campaign with fresh noise at every
    sigma in `sigmas` (z noise `z_factor` times larger), solves it with the
    default options, and returns the error of every identified parameter
    against the truth, with the verdict and, optionally, the gauge-move
    error of the paper's verification.

    Parameters
    ----------
    model : str
        A built-in model name or a model TOML path.
    settings : SimulationSettings
        The poses (their own noise is ignored).
    deviations : dict or None
        True deviations; the paper's Table 2 when None.
    sigmas : tuple of float, [mm]
    verify : bool
        Also run the gauge moves (50) after each solve.
    """

    def __init__(self, model="tx60", settings=None, deviations=None,
                 sigmas=(0.005, 0.01, 0.02, 0.04), z_factor=2.5, verify=False):
        self.model, self.settings, self.deviations = model, settings, deviations
        self.sigmas, self.z_factor, self.verify = tuple(sigmas), float(z_factor), bool(verify)

    def describe(self) -> dict:
        from dataclasses import asdict
        return {"model": str(self.model), "settings": asdict(self.settings) if self.settings
                else None, "deviations": self.deviations, "sigmas": list(self.sigmas),
                "z_factor": self.z_factor, "verify": self.verify}

    def setup(self):
        from dataclasses import replace

        from ..fit.identify import Identification
        from ..kinematics.model_toml import load_model
        from .simulate import SimulationSettings, simulate_campaign

        model = load_model(self.model)
        st = replace(self.settings or SimulationSettings(), sigma=0.0, sigma_z=0.0)
        clean, truth = simulate_campaign(model, self.deviations, st)
        names = list(model.identified)
        t = np.array([truth.deviations.get(n, 0.0) for n in names])
        return {"model": model, "clean": clean, "truth": t, "names": names,
                "ident": Identification(model, clean),
                "p_true": truth.parameters(model)}

    def draw(self, state, k, rng) -> dict:
        from .simulate import add_noise

        out = {}
        for s in self.sigmas:
            r = state["ident"].solve(xyz=add_noise(state["clean"], s, self.z_factor * s, rng))
            est = np.array([r.parameters[n]["deviation"] for n in state["names"]])
            rec = {"error": (est - state["truth"]).tolist(), "verdict": r.verdict}
            if self.verify:
                from ..use.verify import gauge_moves
                model = state["model"]
                p_test = model.with_deviations(r.deviations()).nominal_vector()
                rec["gauge_mean_mm"] = gauge_moves(model, p_test, state["p_true"])["mean_mm"]
            out[f"{s:g}"] = rec
        return out
