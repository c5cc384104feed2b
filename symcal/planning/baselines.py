"""Figures of a design (criteria, O1-O5, stds) and the random campaigns a plan is compared with."""

from __future__ import annotations

import math

import numpy as np

from . import design as D
from .candidates import CandidateSettings


def design_figures(blk: D.Blocks, sel_w, sel_v, m_rows: int) -> dict:
    """Criteria, O1-O5 and predicted stds of a 0/1 design."""
    from ..fit.information import observability_indices

    d = D.design(blk, sel_w, sel_v)
    S = d.S
    out = {"ds": D.criterion_value(S, "ds")}
    L = D._chol(S)
    if L is None:
        out.update({"a_trace": math.inf, "e_min": 0.0, "task_rms_mm": math.inf,
                    "std": [math.inf] * blk.p, "worst_length_std_mm": math.inf,
                    "worst_angle_std_deg": math.inf,
                    "observability": {f"O{k}": 0.0 for k in range(1, 6)}})
        return out
    cov = np.linalg.inv(S)
    std = np.sqrt(np.diag(cov)) * blk.x_to_file
    angle = blk.x_to_file != 1.0
    out["a_trace"] = float(np.trace(cov))
    out["e_min"] = float(np.linalg.eigvalsh(S)[0])
    out["task_rms_mm"] = float(np.sqrt(np.sum(blk.Q * cov))) if blk.Q is not None else None
    out["std"] = std.tolist()
    out["worst_length_std_mm"] = float(std[~angle].max()) if (~angle).any() else 0.0
    out["worst_angle_std_deg"] = float(std[angle].max()) if angle.any() else 0.0
    Dn = 1.0 / np.sqrt(np.diag(S))
    s = np.sqrt(np.clip(np.linalg.eigvalsh(Dn[:, None] * S * Dn[None, :])[::-1], 0, None))
    out["observability"] = observability_indices(s, m_rows)
    out["condition_number"] = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    return out


def _random_figures(blk, allowed, n, P, draws, rng, forced_w=None, forced_v=None):
    """Median figures of `draws` random selections of n points and P pairs."""
    pool = np.flatnonzero(allowed & (~forced_w if forced_w is not None else True))
    free_v = np.flatnonzero(~forced_v) if forced_v is not None else np.arange(blk.m)
    res = []
    for _ in range(draws):
        w = np.zeros(blk.n) if forced_w is None else forced_w.astype(float)
        w[rng.choice(pool, min(n, len(pool)), replace=False)] = 1.0
        v = np.zeros(blk.m) if forced_v is None else forced_v.astype(float)
        if P:
            v[rng.choice(free_v, min(P, len(free_v)), replace=False)] = 1.0
        res.append(design_figures(blk, w, v, int(2 * w.sum() + v.sum())))
    return _median(res)


def _median(res):
    keys = ("ds", "a_trace", "e_min", "worst_length_std_mm", "worst_angle_std_deg")
    out = {k: float(np.median([r[k] for r in res])) for k in keys}
    out["std"] = np.median(np.array([r["std"] for r in res]), axis=0).tolist()
    if res and res[0].get("task_rms_mm") is not None:
        out["task_rms_mm"] = float(np.median([r["task_rms_mm"] for r in res]))
    out["draws"] = len(res)
    out["singular"] = int(sum(not np.isfinite(r["ds"]) for r in res))
    return out


def _simulate_baseline(model, spheres, n, P, cs: CandidateSettings, draws, seed, sigma,
                       deviations=None):
    """Median figures of `symcal simulate`'s own random views of the same spheres.

    With `deviations` (a calibration), the views are reached on the calibrated
    robot and the information is taken there, as the plan's.
    """
    from ..sim.simulate import SimulationSettings, simulate_campaign

    G = len(spheres)
    per = max(3, int(round(n / G)))
    st = SimulationSettings(spheres=tuple(tuple(map(float, c)) for c in spheres.values()),
                            poses_per_sphere=per * draws, n_pairs=P * draws,
                            standoffs=tuple(cs.standoffs), max_tilt=cs.max_tilt, sigma=0.0,
                            sigma_z=0.0, seed=seed)
    camp, _ = simulate_campaign(model, deviations or {}, st)
    centres = {f"S{k + 1}": np.asarray(c, float) for k, c in enumerate(spheres.values())}
    at = model.with_deviations(deviations) if deviations else model
    blk, _ = D.blocks_from_campaign(at, camp, centres, sigma)
    res = []
    gi = blk.group
    for k in range(draws):
        w = np.zeros(blk.n)
        for g in range(G):
            rows = np.flatnonzero(gi == g)
            w[rows[k * per:(k + 1) * per]] = 1.0
        v = np.zeros(blk.m)
        v[k * P:(k + 1) * P] = 1.0
        res.append(design_figures(blk, w, v, int(2 * w.sum() + v.sum())))
    out = _median(res)
    out["poses"] = per * G
    return out


def _equivalent_random_size(blk, allowed, plan_fig, P, draws, rng, forced_w, forced_v, n_plan):
    """Smallest random campaign size (same candidates) whose median matches the plan.

    Matching means a median D_s and worst length and angle stds at least as
    good as the plan's. A coarse search up to 4x the plan, then bisection to
    the pose. None if even 4x the plan does not match.
    """
    def matches(n):
        med = _random_figures(blk, allowed, n, P, draws, rng, forced_w, forced_v)
        return (med["ds"] >= plan_fig["ds"]
                and med["worst_length_std_mm"] <= plan_fig["worst_length_std_mm"]
                and med["worst_angle_std_deg"] <= plan_fig["worst_angle_std_deg"])

    n_max = int(min(4 * n_plan, allowed.sum()))
    lo = n_plan
    for f in (1.0, 1.5, 2.0, 3.0, 4.0):
        n = int(min(round(f * n_plan), n_max))
        if matches(n):
            hi = n
            break
        lo = n
    else:
        return None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if matches(mid):
            hi = mid
        else:
            lo = mid
    return int(hi)


