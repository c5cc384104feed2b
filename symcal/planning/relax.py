"""The convex relaxation and its certified bound (see :mod:`.design`)."""

from __future__ import annotations

import numpy as np

from .blocks import Blocks
from .core import _finish, criterion_value, design, gradient


# -- relaxation ------------------------------------------------------------------------
def _top(g, budget, lo, hi):
    """The vertex of {lo <= u <= hi, sum u = budget} maximising g . u (lo, hi in {0, 1})."""
    u = lo.astype(float).copy()
    free = np.flatnonzero(hi > lo)
    k = int(round(budget - u.sum()))
    if k > 0:
        pick = free[np.argsort(-g[free], kind="stable")[:k]]
        u[pick] = 1.0
    return u


def certified_bound(blk: Blocks, w, v, N, P, criterion="ds", forced_w=None, forced_v=None,
                    allowed_w=None) -> float:
    """Upper bound on the criterion of any design with N points and P pairs (numpy).

    N and P count the rows chosen besides the forced ones.

    By concavity, ``f(u) <= f(w) + grad f(w) . (u - w)`` for every feasible
    ``u``; the maximum of the right-hand side is a top-N selection.
    """
    d = design(blk, w, v)
    f = criterion_value(d.S, criterion, blk.Q)
    if not np.isfinite(f):
        return np.inf
    gw, gv = gradient(blk, d, criterion, blk.Q)
    lo_w, hi_w = _box(blk.n, forced_w, allowed_w)
    lo_v, hi_v = _box(blk.m, forced_v, None)
    uw = _top(gw, N + lo_w.sum(), lo_w, hi_w)
    uv = _top(gv, P + lo_v.sum(), lo_v, hi_v)
    return float(f + gw @ (uw - w) + gv @ (uv - v))


def _box(n, forced, allowed):
    lo = np.zeros(n) if forced is None else np.asarray(forced, float)
    hi = np.ones(n) if allowed is None else np.maximum(np.asarray(allowed, float), lo)
    return lo, hi


def _line_search(blk, d0, d1, criterion, Q, iters=40):
    """Exact maximisation of f on the segment between two designs' block sums."""
    def f(t):
        M11 = (1 - t) * d0.extra["M11"] + t * d1.extra["M11"]
        M22 = (1 - t) * d0.M22 + t * d1.M22
        M21 = (1 - t) * d0.M21 + t * d1.M21
        return criterion_value(_finish(M11, M22, M21, d0.extra["coupling"]).S, criterion, Q)

    a, b = 0.0, 1.0
    gr = (np.sqrt(5) - 1) / 2
    c, e = b - gr * (b - a), a + gr * (b - a)
    fc, fe = f(c), f(e)
    for _ in range(iters):
        if fc >= fe:
            b, e, fe = e, c, fc
            c = b - gr * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, e, fe
            e = a + gr * (b - a)
            fe = f(e)
    t = 0.5 * (a + b)
    return (t, f(t)) if max(f(t), fc, fe) == f(t) else ((c, fc) if fc >= fe else (e, fe))


def relax(blk: Blocks, N: int, P: int, criterion: str = "ds", forced_w=None, forced_v=None,
          allowed_w=None, iters: int = 500, tol: float | None = None, polish: bool = True,
          progress=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Relaxed optimum ``(w, v, info)``; ``info`` has the solver path and any warning.

    Frank-Wolfe with exact line search, then the cvxpy polish on a reduced
    support (Clarabel, then SCS). Each stage is kept only if it improves the
    criterion, so a failing solver never makes the result worse; failures are
    reported in ``info["warnings"]``.
    """
    if allowed_w is not None and not np.all(allowed_w):
        # only the allowed (and forced) candidates can carry weight: relax over those alone
        sub = np.flatnonzero(np.asarray(allowed_w, bool)
                             | (np.zeros(blk.n, bool) if forced_w is None else forced_w))
        ws, vs, info = relax(blk.take(sub, np.arange(blk.m)), N, P, criterion,
                             None if forced_w is None else np.asarray(forced_w)[sub], forced_v,
                             None, iters, tol, polish, progress)
        w = np.zeros(blk.n)
        w[sub] = ws
        return w, vs, info
    lo_w, hi_w = _box(blk.n, forced_w, allowed_w)
    lo_v, hi_v = _box(blk.m, forced_v, None)
    N_new, P_new = N, P
    N, P = N + lo_w.sum(), P + lo_v.sum()  # totals, with the forced rows
    # start: uniform over the free candidates (strictly interior: S is regular
    # whenever the candidate set identifies the parameters)
    def uniform(lo, hi, budget):
        u = lo.copy()
        free = hi > lo
        if free.any():
            u[free] = (budget - lo.sum()) / free.sum()
        return u

    w, v = uniform(lo_w, hi_w, N), uniform(lo_v, hi_v, P)
    d = design(blk, w, v)
    f = criterion_value(d.S, criterion, blk.Q)
    info = {"solver": "frank-wolfe", "iterations": 0, "warnings": []}
    if not np.isfinite(f):
        info["warnings"].append("the relaxation is singular at the uniform design")
        return w, v, info
    if tol is None:
        tol = 1e-3 * blk.p if criterion == "ds" else 1e-4 * abs(f)
    gap = np.inf
    for it in range(iters):
        gw, gv = gradient(blk, d, criterion, blk.Q)
        uw, uv = _top(gw, N, lo_w, hi_w), _top(gv, P, lo_v, hi_v)
        gap = float(gw @ (uw - w) + gv @ (uv - v))
        if gap <= tol:
            break
        on_w, on_v = np.flatnonzero(uw), np.flatnonzero(uv)
        du = design(blk.take(on_w, on_v), uw[on_w], uv[on_v])
        t, ft = _line_search(blk, d, du, criterion, blk.Q)
        if not ft > f:
            break
        w, v = (1 - t) * w + t * uw, (1 - t) * v + t * uv
        d = _finish((1 - t) * d.extra["M11"] + t * du.extra["M11"], (1 - t) * d.M22 + t * du.M22,
                    (1 - t) * d.M21 + t * du.M21, blk.coupling)
        f = ft
        info["iterations"] = it + 1
        if progress is not None:
            progress(it + 1, gap)
    info["frank_wolfe_gap"] = gap
    # each bound is valid on its own: keep the smallest (see certified_bound)
    kw = dict(forced_w=forced_w, forced_v=forced_v, allowed_w=allowed_w)
    info["bound"] = certified_bound(blk, w, v, N_new, P_new, criterion, **kw)
    if polish and criterion == "ds" and blk.coupling is None and blk.prior is None:
        # (the LMI form eliminates one sphere at a time, without a prior)
        w, v = _polish(blk, w, v, N, P, lo_w, hi_w, lo_v, hi_v, d, info)
        info["bound"] = min(info["bound"], certified_bound(blk, w, v, N_new, P_new, criterion,
                                                           **kw))
    info["value"] = criterion_value(design(blk, w, v).S, criterion, blk.Q)
    return w, v, info


def _split_free(u, g, lo, hi, budget, max_free):
    """``(fixed at 1, free, budget left)``: the fractional weights and the 20 zero ones with
    the best gradient are free, at most `max_free` of them."""
    fixed1 = (u >= 1 - 1e-6) | (lo > 0)
    frac = ~fixed1 & (u > 1e-6)
    zero = np.flatnonzero(~fixed1 & ~frac & (hi > lo))
    frac[zero[np.argsort(-g[zero])[:20]]] = True
    idx = np.flatnonzero(frac)
    if len(idx) > max_free:
        idx = idx[np.argsort(-(u[idx] + 1e-9 * g[idx]))[:max_free]]
    fixed = np.flatnonzero(fixed1)
    return fixed, idx, budget - len(fixed)


def _lmi_problem(blk, d, fw, iw, Nw, fv, iv, Nv):
    """The log-det problem over the free weights, the sphere centres eliminated by one LMI
    per sphere (a Schur complement). Returns ``(problem, point weights, pair weights)``."""
    import cvxpy as cp

    p = blk.p
    Dg = 1.0 / np.sqrt(np.maximum(np.diag(d.S), 1e-300))
    Dc = 1.0 / np.sqrt(np.maximum(np.einsum("gii->gi", d.M22), 1e-300))  # (G, 3)
    A = blk.A * Dg
    B = blk.B * Dc[blk.group][:, None, :]
    a = blk.a * Dg
    wv = cp.Variable(len(iw), nonneg=True)
    vv = cp.Variable(len(iv), nonneg=True)
    cons = [wv <= 1, cp.sum(wv) == Nw]
    if len(iv):
        cons += [vv <= 1, cp.sum(vv) == Nv]
    total = np.einsum("jp,jq->pq", a[fv], a[fv])
    if len(iv):
        Ka = np.einsum("jp,jq->jpq", a[iv], a[iv]).reshape(len(iv), -1)
        total = total + cp.reshape(Ka.T @ vv, (p, p), order="C")
    R_all = np.concatenate([A, B], axis=2)
    for g in range(blk.n_groups):
        sel = np.flatnonzero(blk.group[iw] == g)
        fix = fw[blk.group[fw] == g]
        if len(sel) == 0 and len(fix) == 0:
            continue
        Mg = np.einsum("ikr,iks->rs", R_all[fix], R_all[fix])
        if len(sel):
            K = np.einsum("ikr,iks->irs", R_all[iw[sel]], R_all[iw[sel]]).reshape(len(sel), -1)
            Mg = Mg + cp.reshape(K.T @ wv[sel], (p + 3, p + 3), order="C")
        T = cp.Variable((p, p), symmetric=True)
        Z = Mg - cp.bmat([[T, np.zeros((p, 3))], [np.zeros((3, p)), np.zeros((3, 3))]])
        cons.append(0.5 * (Z + Z.T) >> 0)
        total = total + T
    return cp.Problem(cp.Maximize(cp.log_det(total)), cons), wv, vv


def _polish(blk, w, v, N, P, lo_w, hi_w, lo_v, hi_v, d, info, max_free=150):
    """cvxpy LMI relaxation over the fractional candidates (and the best-gradient others).

    Candidates at weight 1 stay fixed, so the conic problem has at most
    `max_free` weights per kind; Clarabel first, SCS as fallback.
    """
    import warnings

    from .._interrupt import solve_conic

    gw, gv = gradient(blk, d, "ds")
    f0 = criterion_value(d.S, "ds")
    fw, iw, Nw = _split_free(w, gw, lo_w, hi_w, N, max_free)
    fv, iv, Nv = _split_free(v, gv, lo_v, hi_v, P, max_free)
    prob, wv, vv = _lmi_problem(blk, d, fw, iw, Nw, fv, iv, Nv)
    for solver in ("CLARABEL", "SCS"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                solve_conic(prob, solver)
        except Exception as exc:  # noqa: BLE001  -- any solver failure falls back
            info["warnings"].append(f"{solver} failed: {type(exc).__name__}: {exc}"[:300])
            continue
        if prob.status not in ("optimal", "optimal_inaccurate") or wv.value is None:
            info["warnings"].append(f"{solver} ended with status {prob.status}")
            continue
        w2 = lo_w.astype(float).copy()
        w2[fw] = 1.0
        w2[iw] = np.clip(wv.value, 0, 1)
        v2 = lo_v.astype(float).copy()
        v2[fv] = 1.0
        if len(iv):
            v2[iv] = np.clip(vv.value, 0, 1)
        w2, v2 = _rebudget(w2, N, lo_w, hi_w), _rebudget(v2, P, lo_v, hi_v)
        f2 = criterion_value(design(blk, w2, v2).S, "ds")
        info["polish"] = {"solver": solver, "status": prob.status, "free_weights":
                          int(len(iw) + len(iv)), "gain": float(f2 - f0)}
        if f2 > f0:
            info["solver"] = f"frank-wolfe + cvxpy {solver}"
            return w2, v2
        return w, v
    info["warnings"].append("the cvxpy polish failed with Clarabel and SCS; the first-order "
                            "(Frank-Wolfe) relaxation is used")
    return w, v


def _rebudget(u, budget, lo, hi):
    free = hi > lo
    for _ in range(20):
        r = budget - u.sum()
        if abs(r) < 1e-10:
            break
        room = np.where(free, hi - u if r > 0 else u - lo, 0)
        if room.sum() <= 0:
            break
        u = u + r * room / room.sum() if r > 0 else u - (-r) * room / room.sum()
        u = np.clip(u, lo, hi)
    return u


