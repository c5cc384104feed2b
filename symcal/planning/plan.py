"""A whole pose plan: candidates, relaxation, rounding, exchange, order and report."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from . import design as D
from .baselines import (_equivalent_random_size, _random_figures,  # noqa: F401
                        _simulate_baseline, design_figures)
from .candidates import CandidateSettings, Candidates, make_candidates
from .order import _order

__all__ = ["PlanSettings", "Plan", "plan_campaign", "design_figures"]


@dataclass(frozen=True)
class PlanSettings:
    """What to plan.

    Attributes
    ----------
    n_poses, n_pairs : int
        New point rows and new distance pairs.
    criterion : {"ds", "a", "task", "e"}
    min_per_sphere : int
        Rows each sphere gets at least (the solve needs 3; 5 leaves room for
        outlier rejection).
    standoff_share : float
        With several stand-offs, each gets at least this share of the poses
        (one stand-off alone is poorly conditioned, the paper's Fig. 9).
    n_spheres : int or None
        Choose this many of the given spheres (sphere placement).
    sigma_point : float, [mm]
        Centring noise the information is whitened with (pairs: sqrt 2 times).
    random_draws : int
        Random campaigns drawn for the comparison.
    seed : int
    """

    n_poses: int = 60
    n_pairs: int = 10
    criterion: str = "ds"
    min_per_sphere: int = 5
    standoff_share: float = 0.25
    n_spheres: int | None = None
    sigma_point: float = 0.02
    random_draws: int = 100
    seed: int = 0

    def check(self):
        if self.criterion not in D.CRITERIA:
            raise InputError(f"--criterion must be one of {', '.join(D.CRITERIA)}, "
                             f"got {self.criterion!r}")
        if self.n_poses < 0 or self.n_pairs < 0:
            raise InputError("--n-poses and --pairs must be >= 0")
        if not 0 <= self.standoff_share <= 0.5:
            raise InputError(f"standoff_share must be in [0, 0.5], got {self.standoff_share}")
        if not self.sigma_point > 0:
            raise InputError(f"--sigma must be positive [mm], got {self.sigma_point}")


@dataclass
class Plan:
    """The result of :func:`plan_campaign`."""

    campaign: object            # Campaign, rows in execution order
    points: np.ndarray          # chosen point candidates (execution order)
    pairs: np.ndarray
    candidates: Candidates
    weights: np.ndarray         # relaxed point weights
    pair_weights: np.ndarray
    model: object = None        # the model the plan was made with
    report: dict = field(default_factory=dict)


# -- the plan --------------------------------------------------------------------------
def _check_budget(st: PlanSettings, G, p, n_existing_rows, n_existing_pairs):
    need = st.min_per_sphere * G
    if st.n_poses < need and n_existing_rows == 0:
        raise InputError(f"--n-poses {st.n_poses} is below the minimum {need}: "
                         f"{st.min_per_sphere} rows for each of {G} spheres")
    rows = 2 * st.n_poses + st.n_pairs + n_existing_rows
    if rows < p + 3 * G:
        raise InputError(f"--n-poses {st.n_poses} and --pairs {st.n_pairs} give {rows} residuals; "
                         f"the {p} parameters and {G} sphere centres need at least {p + 3 * G} "
                         f"(the minimum is --n-poses {max(need, math.ceil((p + 3 * G - st.n_pairs) / 2))})")
    if st.n_pairs + n_existing_pairs == 0:
        raise InputError("--pairs 0: point rows alone leave the global length scale free (the "
                         "paper's Fig. 8); plan at least 1 distance pair")


def plan_campaign(model, spheres: dict, settings: PlanSettings | None = None,
                  candidate_settings: CandidateSettings | None = None, augment=None,
                  q_task=None, task_matrix=None, progress=None, deviations=None) -> Plan:
    """Plan a point + distance campaign.

    Parameters
    ----------
    model : RobotModel
        The nominal model.
    settings, candidate_settings : PlanSettings, CandidateSettings, optional
        What to plan (stand-offs [mm], ...), and how the candidate views are drawn.
    deviations : dict, optional
        ``{name: deviation}`` [mm, deg] of a calibration: the poses are reached
        on it and the Jacobian is taken there (default: the nominal model).
    spheres : dict
        ``{name: (x, y, z)}`` [mm]; with ``settings.n_spheres`` the candidate
        positions, of which that many are chosen.
    augment : Campaign, optional
        An existing campaign whose rows are kept; the plan adds the
        ``n_poses`` / ``n_pairs`` that improve it most. Its sphere groups must
        be named in `spheres`.
    q_task : ndarray (k, n_joints), [deg], optional
        Task poses of the ``task`` criterion (default: 200 random configurations).
    progress : callable, optional
        ``progress(message)`` after each stage (the CLI prints to stderr).
    task_matrix : ndarray (p, p), optional
        The task criterion's matrix itself, in decision units (e.g.
        :func:`design.gauge_task_matrix` of the verification's gauge moves).
    """
    st = settings or PlanSettings()
    st.check()
    cs = candidate_settings or CandidateSettings(seed=st.seed)
    t0 = time.perf_counter()
    timings = {}
    rng = np.random.default_rng(st.seed)
    _check_inputs(st, spheres, augment)
    at = model.with_deviations(deviations) if deviations else model
    cands = make_candidates(model, spheres, cs, p_file=at.nominal_vector() if deviations else None)
    timings["candidates_s"] = time.perf_counter() - t0
    _say(progress, f"{cands.n_point} point and {cands.n_pair} pair candidates",
         timings["candidates_s"])
    names = cands.names
    t = time.perf_counter()
    blk, ex = _information(model, at, cands, spheres, st, augment, q_task, task_matrix, rng)
    n_cand, m_cand = ex["n_cand"], ex["m_cand"]
    forced_w, forced_v = ex["forced_w"], ex["forced_v"]
    timings["information_s"] = time.perf_counter() - t
    _say(progress, "information blocks", timings["information_s"])
    G_plan = st.n_spheres or len(names)
    _check_budget(st, G_plan, blk.p, ex["n_rows"], ex["n_pairs"])
    if st.n_pairs > m_cand:
        raise InputError(f"--pairs {st.n_pairs}: only {m_cand} candidate pairs are reachable "
                         "(raise --pair-candidates or widen the gauge set)")
    _check_identifiable(blk)
    keep, allowed, mass = _choose_spheres(blk, st, names, forced_w, forced_v, augment, timings,
                                          progress)
    pts, prs, w, v, rinfo, xinfo, rounded, warnings_ = _design(
        blk, st, cands, ex["standoff"], forced_w, forced_v, allowed, keep, timings, progress)
    # -- figures -----------------------------------------------------------------------
    sel_w, sel_v = D.mask(blk.n, pts), D.mask(blk.m, prs)
    fig = design_figures(blk, sel_w, sel_v, int(2 * sel_w.sum() + sel_v.sum()))
    bound = rinfo.get("bound", np.inf)
    eff = (math.exp((xinfo["value"] - bound) / blk.p) if st.criterion == "ds"
           and np.isfinite(bound) else None)
    t = time.perf_counter()
    rand, equiv, sim = _baselines(model, blk, st, cs, cands, names, keep, allowed, fig, n_cand,
                                  forced_w, forced_v, augment, rng, deviations)
    timings["baselines_s"] = time.perf_counter() - t
    _say(progress, "random baselines", timings["baselines_s"])
    before = None
    if augment is not None:
        before = design_figures(blk, forced_w * 1.0, forced_v * 1.0, ex["n_rows"])
    ordered, new_prs, total_motion = _order(cands, cs, keep, pts[pts < n_cand],
                                            prs[prs < m_cand])
    offset = 0 if augment is None else len(augment.distance_pairs)
    camp = cands.campaign(ordered, new_prs, pair_offset=offset)
    report = _report(model, st, cands, names, keep, ordered, new_prs, n_cand, m_cand, blk, fig,
                     rinfo, xinfo, rounded, eff, bound, (rand, equiv, sim), total_motion,
                     warnings_, timings, t0, before, mass, deviations)
    return Plan(camp, ordered, new_prs, cands, w[:n_cand], v[:m_cand], at, report)


def _report(model, st, cands, names, keep, ordered, new_prs, n_cand, m_cand, blk, fig, rinfo,
            xinfo, rounded, eff, bound, baselines, total_motion, warnings_, timings, t0, before,
            mass, deviations) -> dict:
    """The plan's report (``plan.json``)."""
    rand, equiv, sim = baselines
    hs = np.unique(cands.standoff)
    report = {
        "model": model.name, "at": "calibrated" if deviations else "nominal",
        "criterion": st.criterion,
        "poses": int(len(ordered)), "pairs": int(len(new_prs)),
        "spheres": {names[g]: cands.spheres[names[g]].tolist() for g in keep},
        "rows_per_sphere": {names[g]: int(np.sum(cands.group[ordered] == g)) for g in keep},
        "rows_per_standoff_mm": {f"{h:g}": int(np.sum(cands.standoff[ordered] == h)) for h in hs},
        "candidates": {"points": int(n_cand), "pairs": int(m_cand), **cands.counts},
        "value": xinfo["value"], "rounded_value": float(rounded),
        "relaxed_value": float(rinfo.get("value", np.nan)), "bound": float(bound),
        "efficiency": eff,
        "relaxation": {k: v_ for k, v_ in rinfo.items() if k not in ("value", "bound")},
        "exchange": {"swaps": xinfo["swaps"], "evaluations": xinfo["evaluations"]},
        "plan": fig,
        "parameters": blk.names,
        "units": ["deg" if a != 1.0 else "mm" for a in blk.x_to_file],
        "random_same_candidates": rand,
        "random_equivalent_poses": equiv,
        "random_simulate_views": sim,
        "joint_motion_deg": total_motion,
        "sigma_point_mm": st.sigma_point,
        "warnings": warnings_,
        "timings_s": {**timings, "total_s": time.perf_counter() - t0},
    }
    if before is not None:
        report["before_augment"] = before
    if mass is not None:  # (was: a NameError when --n-spheres named every sphere)
        report["sphere_weights"] = {names[g]: float(mass[g]) for g in range(len(names))}
    return report


def _check_inputs(st, spheres, augment):
    if st.n_spheres is not None and not 1 <= st.n_spheres <= len(spheres):
        raise InputError(f"--n-spheres {st.n_spheres}: choose between 1 and {len(spheres)} of "
                         "the candidate spheres")
    if augment is not None:
        bad = sorted(set(augment.kind) - {"point", "distance"})
        if bad:
            raise InputError(f"{augment.source}: --augment takes point and distance campaigns; "
                             f"it has {', '.join(bad)} rows")
        missing = [g for g in augment.sphere_groups if g not in spheres]
        if missing:
            raise InputError(f"{augment.source}: sphere {', '.join(missing)} is not in the "
                             "spheres given")


def _information(model, at, cands, spheres, st, augment, q_task, task_matrix, rng):
    """The candidates' information blocks (the existing campaign's appended, forced in),
    and the task matrix. Returns ``(blocks, extra)``."""
    names = cands.names
    blk, groups = D.blocks_from_campaign(at, cands.campaign(), cands.spheres, st.sigma_point)
    remap = np.array([names.index(g) for g in groups])
    blk.group = remap[blk.group]
    blk.n_groups = len(names)
    n_cand, m_cand = blk.n, blk.m
    standoff = cands.standoff.copy()
    forced_w = forced_v = None
    n_exist_rows = n_exist_pairs = 0
    if augment is not None:
        eb, eg = D.blocks_from_campaign(at, augment, spheres, st.sigma_point)
        eb.group = np.array([names.index(g) for g in eg])[eb.group]
        blk = D.Blocks(np.concatenate([blk.A, eb.A]), np.concatenate([blk.B, eb.B]),
                       np.concatenate([blk.group, eb.group]), np.concatenate([blk.a, eb.a]),
                       len(names), blk.names, blk.x_to_file)
        forced_w = np.r_[np.zeros(n_cand, bool), np.ones(eb.n, bool)]
        forced_v = np.r_[np.zeros(m_cand, bool), np.ones(eb.m, bool)]
        standoff = np.r_[standoff, np.full(eb.n, np.nan)]
        n_exist_rows, n_exist_pairs = 2 * eb.n + eb.m, eb.m
    if task_matrix is not None:
        blk.Q = np.asarray(task_matrix, float)
    elif st.criterion == "task" or q_task is not None:
        if q_task is None:
            q_task = rng.uniform(model.limits[:, 0], model.limits[:, 1], (200, model.n_joints))
        blk.Q = D.task_matrix(at, q_task, blk.names)
    return blk, {"n_cand": n_cand, "m_cand": m_cand, "standoff": standoff,
                 "forced_w": forced_w, "forced_v": forced_v, "n_rows": n_exist_rows,
                 "n_pairs": n_exist_pairs}


def _check_identifiable(blk):
    """The candidate set as a whole must identify every parameter."""
    from ..fit.information import decompose, describe_null, null_directions

    S_all = D.design(blk, np.ones(blk.n), np.ones(blk.m)).S
    dec = decompose(_sqrt_psd(S_all))
    if dec.rank < blk.p:
        raise InputError("the candidates cannot identify every parameter of the model (rank "
                         f"{dec.rank} of {blk.p}; free: {describe_null(null_directions(dec, blk.names))}"
                         "); mark fewer parameters, add pairs or widen the views")


def _choose_spheres(blk, st, names, forced_w, forced_v, augment, timings, progress):
    """``(kept sphere indices, allowed candidate mask or None, relaxed weight per sphere)``."""
    if st.n_spheres is None or st.n_spheres >= len(names):
        return np.arange(len(names)), None, None
    t = time.perf_counter()
    w0, _, _ = D.relax(blk, st.n_poses, st.n_pairs, st.criterion, forced_w, forced_v,
                       polish=False, iters=100)  # the weights per sphere, not the optimum
    mass = np.bincount(blk.group, weights=w0 * (1 if forced_w is None else ~forced_w),
                       minlength=len(names))
    keep = np.sort(np.argsort(-mass)[: st.n_spheres])
    if augment is not None:
        keep = np.union1d(keep, np.unique(blk.group[forced_w]))
    timings["sphere_choice_s"] = time.perf_counter() - t
    _say(progress, "sphere choice", timings["sphere_choice_s"])
    return keep, np.isin(blk.group, keep), mass


def _design(blk, st, cands, standoff, forced_w, forced_v, allowed, keep, timings, progress):
    """Relaxation with its bound, rounding (or a greedy start) and the exchange."""
    t = time.perf_counter()
    w, v, rinfo = D.relax(blk, st.n_poses, st.n_pairs, st.criterion, forced_w, forced_v,
                          allowed, polish=True)
    timings["relaxation_s"] = time.perf_counter() - t
    _say(progress, f"relaxation ({rinfo.get('solver')}, {rinfo.get('iterations')} iterations)",
         timings["relaxation_s"])
    warnings_ = list(rinfo["warnings"])
    hs = np.unique(cands.standoff)
    rules = D.Rules(min_per_group=st.min_per_sphere, standoff=standoff,
                    min_per_standoff=(int(math.ceil(st.standoff_share * st.n_poses))
                                      if len(hs) > 1 else 0),
                    forced_w=forced_w, forced_v=forced_v, allowed_w=allowed)
    t = time.perf_counter()
    if np.isfinite(rinfo.get("value", -np.inf)):
        pts, prs = D.round_design(blk, w, v, st.n_poses, st.n_pairs, rules, groups_used=keep)
    else:
        warnings_.append("the relaxation failed; the plan starts from a greedy design")
        pts, prs = D.greedy(blk, st.n_poses, st.n_pairs, rules, st.criterion)
    rounded = D.criterion_value(D.design(blk, D.mask(blk.n, pts), D.mask(blk.m, prs)).S,
                                st.criterion, blk.Q)
    pts, prs, xinfo = D.exchange(blk, pts, prs, rules, st.criterion)
    timings["exchange_s"] = time.perf_counter() - t
    _say(progress, f"rounding and exchange ({xinfo['swaps']} swaps)", timings["exchange_s"])
    return pts, prs, w, v, rinfo, xinfo, rounded, warnings_


def _baselines(model, blk, st, cs, cands, names, keep, allowed, fig, n_cand, forced_w, forced_v,
               augment, rng, deviations):
    """Random campaigns from the same candidates, the random size of equal value, and
    random campaigns drawn the way ``symcal simulate`` draws them."""
    allowed_all = np.ones(blk.n, bool) if allowed is None else allowed
    if forced_w is not None:
        allowed_all = allowed_all & ~forced_w
    rand = equiv = None
    if st.random_draws > 0:
        rand = _random_figures(blk, allowed_all & (np.arange(blk.n) < n_cand), st.n_poses,
                               st.n_pairs, st.random_draws, rng, forced_w, forced_v)
        equiv = _equivalent_random_size(blk, allowed_all & (np.arange(blk.n) < n_cand), fig,
                                        st.n_pairs, st.random_draws, rng, forced_w, forced_v,
                                        st.n_poses)
    sim = None
    if augment is None and st.random_draws > 0 and cands.counts.get("ik") == "closed form":
        # (symcal simulate draws its random views with the closed-form IK)
        chosen = {names[g]: cands.spheres[names[g]] for g in keep}
        sim = _simulate_baseline(model, chosen, st.n_poses, st.n_pairs, cs, st.random_draws,
                                 st.seed + 7, st.sigma_point, deviations=deviations)
    return rand, equiv, sim


def _say(progress, what, seconds):
    if progress:
        progress(f"{what}: {seconds:.1f} s")



def _sqrt_psd(S):
    lam, U = np.linalg.eigh(S)
    return (U * np.sqrt(np.clip(lam, 0, None))).T
