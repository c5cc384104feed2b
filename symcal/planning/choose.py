"""Choosing which recorded rows would have been enough: K of a campaign's rows, by design.

The recorded campaign is the candidate set. Its contact rows (a ball in
sockets) or point rows (a camera centring spheres) are the candidates; the
socket and sphere centres are nuisance parameters, eliminated as in
:mod:`.design`. The rows that cost no measurement are always kept: every
socket spacing whose two sockets keep rows (it enters as the coupling of the
centres, :func:`.blocks.contact_blocks_from_campaign`), and every distance
pair of a camera campaign (forced in).

The model's declared prior is part of the information (the solve's fit is a
MAP fit), so a subset too small to identify every parameter on its own still
has a finite criterion, and the choice stays meaningful at small K.

Criteria (all maximised; the default is ``task``)
-------------------------------------------------
``task``: I-optimal over the recorded configurations: ``-trace(Q S^-1)``
with ``Q`` the information of *all* candidate rows divided by their number.
``trace(Q S^-1)`` is the mean predicted variance, over the recorded rows, of
each row's contact point relative to its socket's mean (and of the
spacings): the parameter error's share of the held-out consistency that a
fit on the subset predicts for rows like the recorded ones. ``ds``: Bayesian
D-optimal, ``log det S``. ``a``, ``e`` as in :mod:`.design`.

The choice is the convex relaxation (Frank-Wolfe, with the certified bound),
rounded, then the exchange.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from . import design as D

__all__ = ["Choice", "choose_rows", "random_subset", "min_rows", "candidate_kind",
           "CHOOSE_CRITERIA"]

CHOOSE_CRITERIA = ("task", "ds", "a", "e")


@dataclass
class Choice:
    """The result of :func:`choose_rows`."""

    campaign: object          # the kept rows (line numbers of the original kept)
    rows: np.ndarray          # kept row indices into the candidate campaign, in its order
    chosen: np.ndarray        # the chosen candidates (contact or point row indices)
    kind: str                 # "contact" or "point"
    report: dict = field(default_factory=dict)


def _blocks(model, campaign, kind, sigma):
    if kind == "tracker":
        from .tracker import tracker_blocks
        return tracker_blocks(model, campaign, sigma)
    if kind == "contact":
        blk, groups = D.contact_blocks_from_campaign(model, campaign, sigma_contact=sigma)
        rows = np.flatnonzero(campaign.kind == "contact")
        return blk, groups, rows, np.zeros(0, bool)
    from ..kinematics.chain import Chain
    from ..measurements.centres import initial_sphere_centres

    C0 = initial_sphere_centres(Chain(model), campaign)
    centres = {g: np.asarray(c, float) for g, c in zip(campaign.sphere_groups, C0)}
    blk, groups = D.blocks_from_campaign(model, campaign, centres, sigma)
    blk.prior = D.prior_precision(model, blk.names, blk.x_to_file)
    return blk, groups, campaign.point_rows, np.ones(blk.m, bool)


def candidate_kind(campaign) -> str:
    """``contact``, ``point`` or ``tracker``: the kind of row a campaign's choice is made of."""
    kinds = set(map(str, campaign.kind))
    if len(campaign.tracker_rows):
        return "tracker"
    if "contact" in kinds:
        if "point" in kinds:
            raise InputError(f"{campaign.source}: the campaign has contact and point rows; "
                             "choosing takes one kind of candidate row")
        return "contact"
    if "point" in kinds:
        return "point"
    raise InputError(f"{campaign.source}: no contact or point rows to choose from (it has "
                     f"{', '.join(sorted(kinds))} rows)")


def choose_rows(model, campaign, k: int, criterion: str = "task", sigma: float | None = None,
                random_draws: int = 20, seed: int = 0, progress=None) -> Choice:
    """Keep `k` of the campaign's contact (or point) rows, chosen by `criterion`.

    Parameters
    ----------
    model : RobotModel
        The model the rows will be fitted with (its identified set and prior).
    campaign : Campaign
        The recorded rows: the candidates.
    k : int
        Contact (or point) rows to keep.
    sigma : float, optional, [mm]
        The row noise the information is whitened with (default: the solve's
        default ``sigma_contact`` / ``sigma_point``).
    criterion : {"task", "ds", "a"}
        ``task``: the mean predicted error of a recorded row's point.
    random_draws, seed : int
        Random k-row subsets the choice is compared with (0 skips it), and their seed.

    Returns
    -------
    Choice
        The kept rows as a campaign (spacing rows whose sockets survive,
        every distance pair), the report: criterion value, relaxed bound,
        the median random k-row subset and the random size that matches the
        choice.
    """
    if criterion not in CHOOSE_CRITERIA:
        raise InputError(f"--criterion must be one of {', '.join(CHOOSE_CRITERIA)} for "
                         f"--choose-from, got {criterion!r}")
    kind = candidate_kind(campaign)
    t0 = time.perf_counter()
    blk, groups, cand_rows, forced_v = _blocks(model, campaign, kind, sigma)
    n = blk.n
    if k < 1:
        raise InputError(f"--rows must be >= 1, got {k}")
    if k > n:
        raise InputError(f"--rows {k}: {campaign.source} has only {n} {kind} rows to choose from")
    ones = np.ones(n)
    everything = D.design(blk, ones, forced_v * 1.0)
    if criterion == "task":
        prior = blk.prior if blk.prior is not None else 0.0
        blk.Q = (everything.S - prior) / n
    timings = {"information_s": time.perf_counter() - t0}
    _say(progress, f"{n} candidate {kind} rows in {blk.n_groups} groups", timings["information_s"])
    if blk.prior is None and D.criterion_value(everything.S, "ds") == -np.inf:
        raise InputError(f"{campaign.source}: even all its {kind} rows cannot identify every "
                         "parameter of the model (and it declares no prior)")
    fv = forced_v if len(forced_v) else None
    need = min_rows(kind)
    pts, prs, rinfo, xinfo = _select(blk, k, criterion, fv, need, progress, timings)
    value = xinfo["value"]
    bound = rinfo.get("bound", np.inf)
    report = {"kind": kind, "criterion": criterion, "candidates": int(n),
              "groups": int(blk.n_groups), "rows": int(k), "value": float(value),
              "relaxed_value": float(rinfo.get("value", np.nan)), "bound": float(bound),
              "parameters": blk.names}
    if criterion == "ds" and np.isfinite(bound):
        report["efficiency"] = float(math.exp((value - bound) / blk.p))
    elif criterion in ("task", "a") and np.isfinite(bound) and bound < 0:
        report["efficiency"] = float(bound / value)  # both negative: <= 1
    report["all_rows_value"] = float(D.criterion_value(everything.S, criterion, blk.Q))
    if random_draws > 0:
        t = time.perf_counter()
        _baselines(report, blk, k, random_draws, seed, criterion, forced_v, need)
        timings["baselines_s"] = time.perf_counter() - t
    if criterion == "task":  # -value: the mean variance in units of sigma^2
        _task_rms(report, _sigma(kind, sigma))
    chosen = cand_rows[np.sort(pts)]
    keep = _kept_rows(campaign, kind, chosen)
    sub = campaign.subset(keep)
    _kept_report(report, campaign, sub, keep, blk.group[pts], groups)
    report["timings_s"] = {**timings, "total_s": time.perf_counter() - t0}
    return Choice(sub, keep, chosen, kind, report)


def _kept_report(report, campaign, sub, keep, chosen_groups, groups):
    """What the kept subset holds, per group, and each kept row's line in the original."""
    counts = {g: int(np.sum(chosen_groups == i)) for i, g in enumerate(groups)}
    report["rows_per_group"] = {g: c for g, c in counts.items() if c}
    report["groups_kept"] = int(sum(1 for c in counts.values() if c))
    report["spacings_kept"] = int(np.sum(sub.kind == "spacing"))
    report["distance_pairs_kept"] = int(len(sub.distance_pairs))
    report["source_lines"] = [int(x) for x in campaign.line[keep]]


def _select(blk, k, criterion, fv, need, progress, timings):
    """Relaxation, rounding and exchange: the `k` rows, with the relaxation's and the
    exchange's reports (a socket keeps at least `need` rows or none)."""
    t = time.perf_counter()
    # 60 Frank-Wolfe steps: the bound is then within about 1% of its limit (the rounding
    # and exchange, not the relaxation, set the plan)
    w, v, rinfo = D.relax(blk, k, 0, criterion, forced_v=fv, polish=False, iters=60)
    timings["relaxation_s"] = time.perf_counter() - t
    _say(progress, f"relaxation ({rinfo['iterations']} Frank-Wolfe iterations)",
         timings["relaxation_s"])
    t = time.perf_counter()
    rules = D.Rules(forced_v=fv)
    if np.isfinite(rinfo.get("value", -np.inf)):
        pts, prs = D.round_design(blk, w, v, k, 0, rules)
    else:
        pts, prs = D.greedy(blk, k, 0, rules, criterion)
    pts, prs, _ = D.exchange(blk, pts, prs, rules, criterion)
    # a socket (sphere) is kept with at least the rows the solve needs, or dropped
    pts = _repair(blk, pts, prs, need, criterion)
    used = np.isin(blk.group, np.unique(blk.group[pts]))
    rules = D.Rules(min_per_group=need, forced_v=fv, allowed_w=used)
    pts, prs, xinfo = D.exchange(blk, pts, prs, rules, criterion)
    timings["exchange_s"] = time.perf_counter() - t
    _say(progress, f"rounding and exchange ({xinfo['swaps']} swaps)", timings["exchange_s"])
    return pts, prs, rinfo, xinfo


def _baselines(report, blk, k, random_draws, seed, criterion, forced_v, need):
    """The median random `k`-row subset, the random size that matches the choice, and the
    random curve over sizes, into `report`."""
    n = blk.n
    rng = np.random.default_rng(seed)
    report["random"] = _random_values(blk, k, random_draws, rng, criterion, forced_v, need)
    report["equivalent_random_rows"] = _equivalent_size(blk, report["value"], k, random_draws,
                                                        rng, criterion, forced_v, need)
    sizes = sorted({min(n, int(round(f * k))) for f in (1, 1.25, 1.5, 2, 3, 4)} | {n})
    report["random_curve"] = {"rows": sizes, "median": [
        _random_values(blk, m, random_draws, rng, criterion, forced_v, need)["median"]
        for m in sizes]}


def _task_rms(report, sig):
    """The task criterion's values as rms predicted errors [mm] (`sig`: the row noise)."""
    for key, src in (("predicted_rms_mm", report["value"]), ("all_rows_predicted_rms_mm",
                                                             report["all_rows_value"]),
                     ("bound_rms_mm", report["bound"])):
        report[key] = float(sig * math.sqrt(max(-src, 0.0)))
    if "random" in report:
        report["random"]["median_rms_mm"] = float(sig * math.sqrt(-report["random"]["median"]))
        report["random_curve"]["median_rms_mm"] = [float(sig * math.sqrt(-v)) for v in
                                                   report["random_curve"]["median"]]


def _sigma(kind, sigma):
    from ..fit.options import SolveOptions

    if sigma is not None:
        return float(sigma)
    o = SolveOptions()
    return {"contact": o.sigma_contact, "tracker": o.sigma_tracker}.get(kind, o.sigma_point)


def min_rows(kind: str) -> int:
    """Rows a socket (contact) or sphere (point) needs in a campaign the solve takes."""
    from ..measurements.campaign import MIN_CONTACT_ROWS, MIN_POINT_ROWS

    if kind == "tracker":
        return 3  # a station's frame: 3 targets' positions not on one line
    return MIN_CONTACT_ROWS if kind == "contact" else MIN_POINT_ROWS


def _value(blk, sel, prs, criterion):
    return D.criterion_value(D.design(blk, sel * 1.0, D.mask(blk.m, prs)).S, criterion, blk.Q)


def _best(blk, sel, prs, idx, sign, criterion):
    """The candidate of `idx` whose addition (sign +1) or removal (-1) pays most (exact)."""
    vals = []
    for i in idx:
        t = sel.copy()
        t[i] = sign > 0
        vals.append(_value(blk, t, prs, criterion))
    j = int(np.argmax(vals))
    return idx[j]


def _repair(blk, pts, prs, need, criterion):
    """No group with fewer than `need` rows: each short group is either filled up (the
    same number of rows leaving the others) or emptied (its rows moving to groups that
    have enough), whichever the criterion prefers."""
    sel = np.zeros(blk.n, bool)
    sel[pts] = True
    for _ in range(blk.n_groups):
        cnt = np.bincount(blk.group[sel], minlength=blk.n_groups)
        short = np.flatnonzero((cnt > 0) & (cnt < need))
        if not len(short):
            break
        g = short[0]
        fill = sel.copy()  # option A: fill g up, take as many from the groups with spare rows
        for _ in range(need - cnt[g]):
            out = np.flatnonzero(~fill & (blk.group == g))
            if not len(out):
                break
            fill[_best(blk, fill, prs, out, +1, criterion)] = True
        while fill.sum() > sel.sum():
            c = np.bincount(blk.group[fill], minlength=blk.n_groups)
            inside = np.flatnonzero(fill & (blk.group != g) & (c[blk.group] > need))
            if not len(inside):
                break
            fill[_best(blk, fill, prs, inside, -1, criterion)] = False
        empty = sel.copy()  # option B: empty g, its rows move to groups with enough rows
        empty[blk.group == g] = False
        while empty.sum() < sel.sum():
            c = np.bincount(blk.group[empty], minlength=blk.n_groups)
            out = np.flatnonzero(~empty & (c[blk.group] >= need))
            if not len(out):
                break
            empty[_best(blk, empty, prs, out, +1, criterion)] = True
        ok_fill = (fill.sum() == sel.sum()
                   and np.bincount(blk.group[fill], minlength=blk.n_groups)[g] >= need)
        ok_empty = empty.sum() == sel.sum()
        if ok_fill and (not ok_empty or _value(blk, fill, prs, criterion)
                        >= _value(blk, empty, prs, criterion)):
            sel = fill
        elif ok_empty:
            sel = empty
        else:
            raise InputError(f"cannot keep {int(sel.sum())} rows with at least {need} in every "
                             "socket (sphere) used; ask for more rows")
    return np.flatnonzero(sel)


def random_subset(group, k: int, need: int, rng) -> np.ndarray:
    """A random `k` of the candidates (group index each), every group used keeping at least
    `need` rows: the random draws a choice is compared with, valid campaigns as the choice.

    Rows of a short group are redrawn among the groups that have enough.
    """
    group = np.asarray(group)
    n = len(group)
    sel = np.zeros(n, bool)
    sel[rng.choice(n, k, replace=False)] = True
    for _ in range(n):
        cnt = np.bincount(group[sel], minlength=group.max() + 1)
        short = (cnt > 0) & (cnt < need)
        if not short.any():
            return np.flatnonzero(sel)
        drop = sel & short[group]
        sel[drop] = False
        pool = np.flatnonzero(~sel & ~drop & (cnt[group] >= need))
        if len(pool) < drop.sum():
            pool = np.flatnonzero(~sel)
        sel[rng.choice(pool, int(drop.sum()), replace=False)] = True
    raise InputError(f"cannot draw {k} rows with at least {need} in every socket used")


def _kept_rows(campaign, kind, chosen):
    """The chosen rows, the spacings between sockets that keep rows, every distance pair."""
    c = campaign
    groups = set(map(str, c.group[chosen]))
    extra = [i for i, a, b, _ in c.spacing_pairs() if a in groups and b in groups]
    if kind == "point":
        extra += list(np.flatnonzero(c.kind == "distance"))
    return np.sort(np.concatenate([chosen, np.array(extra, int)]))


def _random_values(blk, k, draws, rng, criterion, forced_v, need):
    vals = []
    for _ in range(draws):
        w = D.mask(blk.n, random_subset(blk.group, k, need, rng))
        vals.append(D.criterion_value(D.design(blk, w, forced_v * 1.0).S, criterion, blk.Q))
    vals = np.array(vals)
    return {"draws": int(draws), "median": float(np.median(vals)),
            "best": float(np.max(vals)), "worst": float(np.min(vals))}


def _equivalent_size(blk, value, k, draws, rng, criterion, forced_v, need):
    """Smallest random subset size whose median criterion reaches the choice's value.

    None when even all the candidates do not reach it (then the equivalent
    size is "more than were recorded").
    """
    def med(m):
        return _random_values(blk, m, draws, rng, criterion, forced_v, need)["median"]

    if med(blk.n) < value:
        return None
    lo, hi = k, blk.n  # med(lo) < value (the choice beats random k) unless equal
    if med(lo) >= value:
        return int(lo)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if med(mid) >= value:
            hi = mid
        else:
            lo = mid
    return int(hi)


def _say(progress, what, seconds):
    if progress:
        progress(f"{what}: {seconds:.2f} s")
