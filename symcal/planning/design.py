"""Optimal design of a point + distance campaign with the sphere centres as nuisance.

Information
-----------
A point candidate ``i`` of sphere ``g`` contributes two whitened residual
rows ``[A_i  B_i]`` (robot parameters, sphere centre); a pair candidate ``j``
one row ``a_j`` (robot parameters only). With weights ``w`` and ``v`` the
information on the robot parameters, the sphere centres estimated too, is the
Schur complement

    S(w, v) = sum_j v_j a_j^T a_j + sum_g (M_g11 - M_g12 M_g22^-1 M_g21),
    M_g = sum_{i in g} w_i [A_i B_i]^T [A_i B_i].

``S`` is matrix-concave in ``(w, v)``. Its derivative along ``w_i`` is
``C_i^T C_i`` with ``C_i = A_i - B_i M_g22^-1 M_g21`` (the candidate's rows
with its sphere eliminated), so every criterion's gradient is one batched
contraction. Adding candidate ``i`` to a design changes ``S`` by the rank-2
term ``C_i^T (I + B_i M_g22^-1 B_i^T)^-1 C_i``; removing it by
``-C_i^T (I - B_i M_g22^-1 B_i^T)^-1 C_i``: the exchange works with these
low-rank updates and never rebuilds ``S``.

Criteria (all maximised)
------------------------
``ds``: log det S. ``a``: -trace(S^-1). ``task``: -mean over task poses of
the predicted tool-position variance, -trace(Q S^-1). ``e``: lambda_min(S).

Relaxation and bound
--------------------
The continuous problem (0 <= w <= 1, sum w = N, 0 <= v <= 1, sum v = P) is
concave. It is solved by Frank-Wolfe with exact line search in numpy (the
linear oracle is a top-N selection), then polished with cvxpy (Clarabel, SCS
as fallback) on the support plus the candidates with the largest gradients,
in the LMI form ``max log det(sum_j v_j a_j^T a_j + sum_g T_g)`` s.t.
``[[M_g11 - T_g, M_g12], [M_g21, M_g22]] >= 0``. Whatever solved it, the bound
``f* <= f(w) + max_{u feasible} grad f(w) . (u - w)`` (concavity: the
supporting hyperplane, i.e. the Frank-Wolfe duality gap) is recomputed in
numpy over *all* candidates, so it is certified independently of the solver.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Blocks", "blocks_from_campaign", "Design", "CRITERIA", "criterion_value",
           "relax", "certified_bound", "exchange", "exchange_from_scratch", "greedy"]

CRITERIA = ("ds", "a", "task", "e")


@dataclass
class Blocks:
    """Whitened Jacobian blocks of the candidates, in decision units (mm, mrad).

    Attributes
    ----------
    A : ndarray (n, 2, p)
    B : ndarray (n, 2, 3)
    group : ndarray (n,) int
    a : ndarray (m, p)
    n_groups : int
    names : list of str
        The identified parameters.
    x_to_file : ndarray (p,)
        Multiply a decision-unit std by this for mm / deg.
    Q : ndarray (p, p) or None
        Task matrix: mean of J_t^T J_t over task poses (tool position).
    """

    A: np.ndarray
    B: np.ndarray
    group: np.ndarray
    a: np.ndarray
    n_groups: int
    names: list
    x_to_file: np.ndarray
    Q: np.ndarray | None = None

    @property
    def p(self) -> int:
        return self.A.shape[2] if self.A.size else self.a.shape[1]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.a.shape[0]

    def take(self, points, pairs) -> "Blocks":
        return Blocks(self.A[points], self.B[points], self.group[points], self.a[pairs],
                      self.n_groups, self.names, self.x_to_file, self.Q)


def blocks_from_campaign(model, campaign, centres: dict, sigma_point: float | None = None,
                         sigma_distance: float | None = None) -> tuple[Blocks, list]:
    """Blocks of every point row and distance pair of `campaign`, from the solve's row functions.

    The same compiled per-row residual Jacobians the solve maps over its rows
    (:mod:`symcal.rowfuns`), evaluated at the model's parameters (zero
    deviation) and the given centres, whitened by the default or given sigmas.

    Parameters
    ----------
    centres : dict
        ``{group: (3,)}`` sphere centres [mm] the Jacobian is taken at.

    Returns
    -------
    blocks : Blocks
        Point blocks in campaign row order, pair rows in the order of
        ``campaign.distance_pairs``.
    groups : list of str
        The sphere name of each group index (first appearance).
    """
    from ..chain import DEG, Chain
    from ..options import SolveOptions
    from ..rowfuns import row_functions

    opts = SolveOptions(**{k: v for k, v in (("sigma_point", sigma_point),
                                             ("sigma_distance", sigma_distance)) if v is not None})
    names = list(model.identified)
    nid = len(names)
    is_angle = np.array([model.is_angle(n) for n in names])
    x_to_internal = np.where(is_angle, 1e-3, 1.0)
    chain = Chain(model)
    rows = row_functions(chain, x_to_internal)
    pr = campaign.point_rows
    groups = [str(g) for g in dict.fromkeys(campaign.group[pr])]
    missing = [g for g in groups if g not in centres]
    if missing:
        raise ValueError(f"no centre for sphere {', '.join(missing)}")
    gidx = {g: k for k, g in enumerate(groups)}
    group = np.array([gidx[g] for g in campaign.group[pr]], int)
    d0 = np.zeros(nid)
    m = len(pr)
    A, B = np.zeros((m, 2, nid)), np.zeros((m, 2, 3))
    if m:
        C = np.array([centres[g] for g in campaign.group[pr]], float).T
        _, J = rows.point["rj"].map(m)(np.radians(campaign.q[pr]).T, campaign.xyz[pr].T, d0, C,
                 np.full((1, m), 1.0 / opts.sigma_point))
        J = np.asarray(J).reshape(2, m, nid + 3).transpose(1, 0, 2)
        A, B = J[:, :, :nid], J[:, :, nid:]
    pairs = campaign.distance_pairs
    a = np.zeros((len(pairs), nid))
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        k = len(pairs)
        _, J = rows.distance["rj"].map(k)(np.radians(campaign.q[i]).T, campaign.xyz[i].T, np.radians(campaign.q[j]).T,
                 campaign.xyz[j].T, campaign.length[i][None, :], d0,
                 np.full((1, k), 1.0 / opts.sigma_distance_value))
        a = np.asarray(J).reshape(k, nid)
    return Blocks(A, B, group, a, len(groups), names, np.where(is_angle, 1e-3 / DEG, 1.0)), groups


def task_matrix(model, q_task, ident_names) -> np.ndarray:
    """Mean ``J_t^T J_t`` of the tool position over task poses, decision units [mm^2 / unit^2]."""
    from ..chain import Chain

    chain = Chain(model)
    J = chain.tool_position_jacobian(q_task)
    idx = [model.index(n) for n in ident_names]
    scale = np.array([1e-3 if model.is_angle(n) else 1.0 for n in ident_names])
    Jd = J[:, :, idx] * scale
    return np.einsum("tkp,tkq->pq", Jd, Jd) / len(Jd)


def gauge_task_matrix(model, qa, qb, ident_names) -> np.ndarray:
    """Mean ``g g^T`` over gauge moves, ``g = u^T (J_a - J_b)`` with u the move direction.

    ``trace(Q S^-1)`` is then the mean predicted variance of the executed
    gauge length [mm^2]: the ``task`` criterion for the paper's verification.
    """
    from ..chain import Chain

    chain = Chain(model)
    idx = [model.index(n) for n in ident_names]
    scale = np.array([1e-3 if model.is_angle(n) else 1.0 for n in ident_names])
    Ja = chain.tool_position_jacobian(qa)[:, :, idx] * scale
    Jb = chain.tool_position_jacobian(qb)[:, :, idx] * scale
    Pa, Pb = chain.tool_pose(qa)[:, :3, 3], chain.tool_pose(qb)[:, :3, 3]
    u = (Pa - Pb) / np.linalg.norm(Pa - Pb, axis=1, keepdims=True)
    g = np.einsum("tk,tkp->tp", u, Ja - Jb)
    return g.T @ g / len(g)


# -- the Schur complement and its pieces ----------------------------------------------
@dataclass
class Design:
    """The information of a weighted design, with what the gradients and updates need."""

    S: np.ndarray                  # (p, p)
    M22: np.ndarray                # (G, 3, 3)
    M21: np.ndarray                # (G, 3, p)
    H: np.ndarray                  # (G, 3, p) = M22^-1 M21
    M22inv: np.ndarray             # (G, 3, 3)
    extra: dict = field(default_factory=dict)


def _group_sums(blk: Blocks, w):
    G, p = blk.n_groups, blk.p
    BB = np.einsum("i,ikr,iks->irs", w, blk.B, blk.B)
    BA = np.einsum("i,ikr,ikp->irp", w, blk.B, blk.A)
    M22 = np.zeros((G, 3, 3))
    M21 = np.zeros((G, 3, p))
    np.add.at(M22, blk.group, BB)
    np.add.at(M21, blk.group, BA)
    return M22, M21


def design(blk: Blocks, w, v, base: Design | None = None) -> Design:
    """:class:`Design` of weights `w` (points) and `v` (pairs)."""
    w, v = np.asarray(w, float), np.asarray(v, float)
    iw, iv = np.flatnonzero(w), np.flatnonzero(v)  # sparse designs cost their rows only
    if len(iw) < len(w) or len(iv) < len(v):
        blk, w, v = blk.take(iw, iv), w[iw], v[iv]
    M11 = np.einsum("i,ikp,ikq->pq", w, blk.A, blk.A) + np.einsum("j,jp,jq->pq", v, blk.a, blk.a)
    M22, M21 = _group_sums(blk, w)
    return _finish(M11, M22, M21)


def _finish(M11, M22, M21) -> Design:
    G = M22.shape[0]
    M22inv = np.zeros_like(M22)
    for g in range(G):
        if np.trace(M22[g]) > 0:
            M22inv[g] = np.linalg.pinv(M22[g], rcond=1e-12, hermitian=True)
    H = M22inv @ M21
    S = M11 - np.einsum("grp,grq->pq", M21, H)
    S = 0.5 * (S + S.T)
    d = Design(S, M22, M21, H, M22inv)
    d.extra["M11"] = M11
    return d


def _chol(S):
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        return None


def criterion_value(S, criterion: str, Q=None) -> float:
    """The criterion of information matrix `S` (-inf where S is singular)."""
    L = _chol(S)
    if L is None:
        return -np.inf
    if criterion == "ds":
        return float(2 * np.sum(np.log(np.diag(L))))
    if criterion == "e":
        return float(np.linalg.eigvalsh(S)[0])
    Sinv = np.linalg.inv(S)
    if criterion == "a":
        return -float(np.trace(Sinv))
    if criterion == "task":
        return -float(np.sum(Q * Sinv))
    raise ValueError(criterion)


def _criterion_gradient_matrix(S, criterion, Q=None):
    """G such that d f = tr(G dS)."""
    if criterion == "ds":
        return np.linalg.inv(S)
    if criterion == "e":
        lam, U = np.linalg.eigh(S)
        return np.outer(U[:, 0], U[:, 0])
    Sinv = np.linalg.inv(S)
    if criterion == "a":
        return Sinv @ Sinv
    return Sinv @ Q @ Sinv


def eliminated(blk: Blocks, d: Design) -> np.ndarray:
    """C_i = A_i - B_i H_g, shape (n, 2, p)."""
    return blk.A - np.einsum("ikr,irp->ikp", blk.B, d.H[blk.group])


def gradient(blk: Blocks, d: Design, criterion: str, Q=None):
    """(df/dw (n,), df/dv (m,)) at design `d`."""
    Gm = _criterion_gradient_matrix(d.S, criterion, Q)
    C = eliminated(blk, d)
    gw = np.einsum("ikp,pq,ikq->i", C, Gm, C)
    gv = np.einsum("jp,pq,jq->j", blk.a, Gm, blk.a)
    return gw, gv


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
        return criterion_value(_finish(M11, M22, M21).S, criterion, Q)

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
                    (1 - t) * d.M21 + t * du.M21)
        f = ft
        info["iterations"] = it + 1
        if progress is not None:
            progress(it + 1, gap)
    info["frank_wolfe_gap"] = gap
    # each bound is valid on its own: keep the smallest (see certified_bound)
    kw = dict(forced_w=forced_w, forced_v=forced_v, allowed_w=allowed_w)
    info["bound"] = certified_bound(blk, w, v, N_new, P_new, criterion, **kw)
    if polish and criterion == "ds":
        w, v = _polish(blk, w, v, N, P, lo_w, hi_w, lo_v, hi_v, d, info)
        info["bound"] = min(info["bound"], certified_bound(blk, w, v, N_new, P_new, criterion,
                                                           **kw))
    info["value"] = criterion_value(design(blk, w, v).S, criterion, blk.Q)
    return w, v, info


def _polish(blk, w, v, N, P, lo_w, hi_w, lo_v, hi_v, d, info, max_free=150):
    """cvxpy LMI relaxation over the fractional candidates (and the best-gradient others).

    Candidates at weight 1 stay fixed, so the conic problem has at most
    `max_free` weights per kind; Clarabel first, SCS as fallback.
    """
    import cvxpy as cp

    gw, gv = gradient(blk, d, "ds")
    f0 = criterion_value(d.S, "ds")

    def split(u, g, lo, hi, budget):
        fixed1 = (u >= 1 - 1e-6) | (lo > 0)
        frac = ~fixed1 & (u > 1e-6)
        zero = np.flatnonzero(~fixed1 & ~frac & (hi > lo))
        frac[zero[np.argsort(-g[zero])[:20]]] = True
        idx = np.flatnonzero(frac)
        if len(idx) > max_free:
            idx = idx[np.argsort(-(u[idx] + 1e-9 * g[idx]))[:max_free]]
        fixed = np.flatnonzero(fixed1)
        return fixed, idx, budget - len(fixed)

    fw, iw, Nw = split(w, gw, lo_w, hi_w, N)
    fv, iv, Nv = split(v, gv, lo_v, hi_v, P)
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
    prob = cp.Problem(cp.Maximize(cp.log_det(total)), cons)
    import warnings
    for solver in ("CLARABEL", "SCS"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver=solver)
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


# -- integer designs ------------------------------------------------------------------
@dataclass
class Rules:
    """Constraints of an integer plan.

    ``min_per_group``: rows per sphere; ``standoff`` (n,) with
    ``min_per_standoff`` rows at each value; ``forced_w`` / ``forced_v``
    candidates always in (augmentation); ``allowed_w`` candidates that may be
    chosen.
    """

    min_per_group: int = 0
    standoff: np.ndarray | None = None
    min_per_standoff: int = 0
    forced_w: np.ndarray | None = None
    forced_v: np.ndarray | None = None
    allowed_w: np.ndarray | None = None


def _counts(sel, blk, rules):
    by_g = np.bincount(blk.group[sel], minlength=blk.n_groups)
    by_h = {}
    if rules.standoff is not None:
        hs, cnt = np.unique(rules.standoff[sel], return_counts=True)
        by_h = dict(zip(hs.tolist(), cnt.tolist()))
    return by_g, by_h


def round_design(blk: Blocks, w, v, N, P, rules: Rules, groups_used=None):
    """Integer selection (point indices, pair indices) from relaxed weights, meeting the rules."""
    forced_w = np.zeros(blk.n, bool) if rules.forced_w is None else rules.forced_w.astype(bool)
    allowed = np.ones(blk.n, bool) if rules.allowed_w is None else rules.allowed_w.astype(bool)
    groups_used = np.unique(blk.group[allowed & ~forced_w]) if groups_used is None else groups_used
    sel = list(np.flatnonzero(forced_w))
    chosen = np.zeros(blk.n, bool)
    chosen[sel] = True
    order = np.argsort(-w, kind="stable")
    # first the per-sphere minimum, then the per-stand-off minimum, then by weight
    for g in groups_used:
        cand = [i for i in order if blk.group[i] == g and allowed[i] and not chosen[i]]
        have = int(np.sum(chosen & (blk.group == g)))
        for i in cand[: max(0, rules.min_per_group - have)]:
            chosen[i] = True
    if rules.standoff is not None and rules.min_per_standoff:
        for h in np.unique(rules.standoff[allowed]):
            have = int(np.sum(chosen & (rules.standoff == h) & ~forced_w))
            cand = [i for i in order if rules.standoff[i] == h and allowed[i] and not chosen[i]
                    and blk.group[i] in groups_used]
            for i in cand[: max(0, rules.min_per_standoff - have)]:
                chosen[i] = True
    n_forced = int(forced_w.sum())
    for i in order:
        if chosen.sum() - n_forced >= N:
            break
        if allowed[i] and not chosen[i] and blk.group[i] in groups_used:
            chosen[i] = True
    forced_v = np.zeros(blk.m, bool) if rules.forced_v is None else rules.forced_v.astype(bool)
    cv = forced_v.copy()
    for j in np.argsort(-v, kind="stable"):
        if cv.sum() - forced_v.sum() >= P:
            break
        cv[j] = True
    return np.flatnonzero(chosen), np.flatnonzero(cv)


def _lowrank(blk, d, idx, sign, criterion, Q):
    """Criterion change of adding (sign +1) or removing (-1) each point candidate in `idx`."""
    A, B, g = blk.A[idx], blk.B[idx], blk.group[idx]
    C = A - np.einsum("ikr,irp->ikp", B, d.H[g])
    K = np.eye(2) + sign * np.einsum("ikr,irs,ils->ikl", B, d.M22inv[g], B)  # (k, 2, 2)
    return _rank_update_gain(d, C, np.linalg.inv(K), sign, criterion, Q)


def _rank_update_gain(d, C, W, sign, criterion, Q):
    """Gain of S -> S + sign C^T W C for stacks C (k, r, p), W (k, r, r)."""
    Sinv = d.extra.get("Sinv")
    if Sinv is None:
        Sinv = d.extra["Sinv"] = np.linalg.inv(d.S)
    r = C.shape[1]
    CSC = np.einsum("ikp,pq,ilq->ikl", C, Sinv, C)
    X = np.eye(r) + sign * W @ CSC
    if criterion == "ds":
        sgn, ld = np.linalg.slogdet(X)
        return np.where(sgn > 0, ld, -np.inf)
    if criterion in ("a", "task"):
        Qm = np.eye(len(Sinv)) if criterion == "a" else Q
        K = Sinv @ Qm @ Sinv
        CKC = np.einsum("ikp,pq,ilq->ikl", C, K, C)
        # (S + s C^T W C)^-1 = S^-1 - s S^-1 C^T (W^-1 + s C S^-1 C^T)^-1 C S^-1
        inner = np.linalg.inv(np.linalg.inv(W) + sign * CSC)
        return sign * np.einsum("ikl,ilk->i", inner, CKC)
    lam0 = np.linalg.eigvalsh(d.S)[0]
    Snew = d.S[None] + sign * np.einsum("ikp,ikl,ilq->ipq", C, W, C)
    return np.linalg.eigvalsh(Snew)[:, 0] - lam0


def _pair_gain(blk, d, idx, sign, criterion, Q):
    C = blk.a[idx][:, None, :]
    W = np.ones((len(idx), 1, 1))
    return _rank_update_gain(d, C, W, sign, criterion, Q)


def _removable(sel, blk, rules, forced):
    by_g, by_h = _counts(sel, blk, rules)
    ok = ~forced[sel]
    ok &= by_g[blk.group[sel]] > rules.min_per_group
    if rules.standoff is not None and rules.min_per_standoff:
        ok &= np.array([bool(np.isnan(h)) or by_h[h] > rules.min_per_standoff
                       for h in rules.standoff[sel]])
    return ok


def exchange(blk: Blocks, points, pairs, rules: Rules, criterion: str = "ds", max_iter=2000,
             lowrank: bool = True, tol: float = 1e-10):
    """DETMAX-style exchange: add the best candidate, remove the worst, while it pays.

    Points and pairs are exchanged within their own budgets. With
    ``lowrank=False`` every trial recomputes the criterion from the selected
    rows (the reference the benchmark measures the low-rank updates against).

    Returns
    -------
    points, pairs : ndarray of int
    info : dict
        ``value``, ``swaps``, ``evaluations``.
    """
    Q = blk.Q
    forced_w = np.zeros(blk.n, bool) if rules.forced_w is None else rules.forced_w.astype(bool)
    forced_v = np.zeros(blk.m, bool) if rules.forced_v is None else rules.forced_v.astype(bool)
    allowed = np.ones(blk.n, bool) if rules.allowed_w is None else rules.allowed_w.astype(bool)
    sel_w = np.zeros(blk.n, bool)
    sel_w[points] = True
    sel_v = np.zeros(blk.m, bool)
    sel_v[pairs] = True
    d = design(blk, sel_w * 1.0, sel_v * 1.0)
    value = criterion_value(d.S, criterion, Q)
    swaps = evals = 0
    if not np.isfinite(value):
        return np.flatnonzero(sel_w), np.flatnonzero(sel_v), {"value": value, "swaps": 0,
                                                              "evaluations": 0}
    gain_of = _lowrank if lowrank else _scratch_gain
    pair_gain_of = _pair_gain if lowrank else _scratch_pair_gain
    for _ in range(max_iter):
        improved = False
        # -- points: add the best outside, then remove the worst inside ----------
        out = np.flatnonzero(~sel_w & allowed)
        if len(out):
            g_add = gain_of(blk, d, out, +1, criterion, Q) if lowrank else \
                _scratch_gain(blk, sel_w, sel_v, out, +1, criterion, Q)
            evals += len(out)
            i = out[int(np.argmax(g_add))]
            trial = sel_w.copy()
            trial[i] = True
            d_add = design(blk, trial * 1.0, sel_v * 1.0)
            inside = np.flatnonzero(trial)
            can = _removable(inside, blk, rules, forced_w)
            can &= inside != i
            if can.any():
                cand = inside[can]
                g_rem = gain_of(blk, d_add, cand, -1, criterion, Q) if lowrank else \
                    _scratch_gain(blk, trial, sel_v, cand, -1, criterion, Q)
                evals += len(cand)
                j = cand[int(np.argmax(g_rem))]
                trial[j] = False
                d_new = design(blk, trial * 1.0, sel_v * 1.0)
                v_new = criterion_value(d_new.S, criterion, Q)
                if v_new > value + tol * max(1.0, abs(value)):
                    sel_w, d, value = trial, d_new, v_new
                    swaps += 1
                    improved = True
        # -- pairs --------------------------------------------------------------------
        outv = np.flatnonzero(~sel_v)
        if len(outv) and sel_v.sum() > forced_v.sum():
            g_add = pair_gain_of(blk, d, outv, +1, criterion, Q) if lowrank else \
                _scratch_pair_gain(blk, sel_w, sel_v, outv, +1, criterion, Q)
            evals += len(outv)
            i = outv[int(np.argmax(g_add))]
            trial = sel_v.copy()
            trial[i] = True
            d_add = design(blk, sel_w * 1.0, trial * 1.0)
            inside = np.flatnonzero(trial & ~forced_v)
            inside = inside[inside != i]
            if len(inside):
                g_rem = pair_gain_of(blk, d_add, inside, -1, criterion, Q) if lowrank else \
                    _scratch_pair_gain(blk, sel_w, trial, inside, -1, criterion, Q)
                evals += len(inside)
                j = inside[int(np.argmax(g_rem))]
                trial[j] = False
                d_new = design(blk, sel_w * 1.0, trial * 1.0)
                v_new = criterion_value(d_new.S, criterion, Q)
                if v_new > value + tol * max(1.0, abs(value)):
                    sel_v, d, value = trial, d_new, v_new
                    swaps += 1
                    improved = True
        if not improved:
            break
    return np.flatnonzero(sel_w), np.flatnonzero(sel_v), {"value": float(value), "swaps": swaps,
                                                          "evaluations": evals}


def _scratch_gain(blk, sel_w, sel_v, idx, sign, criterion, Q):
    """Reference: the criterion recomputed from all selected rows for every trial."""
    base = criterion_value(design(blk, sel_w * 1.0, sel_v * 1.0).S, criterion, Q)
    out = np.empty(len(idx))
    for k, i in enumerate(idx):
        t = sel_w.copy()
        t[i] = sign > 0
        out[k] = criterion_value(design(blk, t * 1.0, sel_v * 1.0).S, criterion, Q) - base
    return out


def _scratch_pair_gain(blk, sel_w, sel_v, idx, sign, criterion, Q):
    base = criterion_value(design(blk, sel_w * 1.0, sel_v * 1.0).S, criterion, Q)
    out = np.empty(len(idx))
    for k, j in enumerate(idx):
        t = sel_v.copy()
        t[j] = sign > 0
        out[k] = criterion_value(design(blk, sel_w * 1.0, t * 1.0).S, criterion, Q) - base
    return out


def exchange_from_scratch(blk, points, pairs, rules, criterion="ds", max_iter=2000):
    """:func:`exchange` recomputing every trial from scratch (for the benchmark)."""
    return exchange(blk, points, pairs, rules, criterion, max_iter, lowrank=False)


def greedy(blk: Blocks, N, P, rules: Rules, criterion: str = "ds"):
    """Fallback without a relaxation: sequential greedy with low-rank gains.

    The rules' minimum rows come first (ranked by the gradient at the
    uniform design), then one candidate at a time with the largest gain. A
    tiny ridge keeps the first, still singular, steps finite.
    """
    allowed = np.ones(blk.n, bool) if rules.allowed_w is None else rules.allowed_w.astype(bool)
    w0 = allowed * (N / max(allowed.sum(), 1))
    v0 = np.full(blk.m, P / max(blk.m, 1))
    d0 = design(blk, w0, v0)
    d0.S = d0.S + 1e-9 * np.trace(d0.S) * np.eye(blk.p)
    gw, gv = gradient(blk, d0, "ds")
    points, pairs = round_design(blk, np.where(allowed, gw, -np.inf), gv, 0, 0, rules)
    w = np.zeros(blk.n)
    w[points] = 1.0
    v = np.zeros(blk.m)
    n_forced_w = 0 if rules.forced_w is None else int(rules.forced_w.sum())
    n_forced_v = 0 if rules.forced_v is None else int(rules.forced_v.sum())
    if rules.forced_v is not None:
        v[rules.forced_v.astype(bool)] = 1.0
    while w.sum() - n_forced_w < N or v.sum() - n_forced_v < P:
        d = design(blk, w, v)
        d.S = d.S + 1e-9 * max(np.trace(d.S), 1e-300) * np.eye(blk.p)
        if w.sum() - n_forced_w < N:
            idx = np.flatnonzero((w == 0) & allowed)
            gain = _lowrank(blk, d, idx, +1, criterion, blk.Q)
            w[idx[int(np.argmax(gain))]] = 1.0
        else:
            idx = np.flatnonzero(v == 0)
            v[idx[int(np.argmax(_pair_gain(blk, d, idx, +1, criterion, blk.Q)))]] = 1.0
    return np.flatnonzero(w), np.flatnonzero(v)
