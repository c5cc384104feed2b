"""Integer designs: rounding, the DETMAX exchange with rank-2 updates, greedy (see :mod:`.design`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blocks import Blocks
from .core import criterion_value, design, gradient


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
    K = np.eye(B.shape[1]) + sign * np.einsum("ikr,irs,ils->ikl", B, d.M22inv[g], B)  # (k, r, r)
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
    return _Exchange(blk, rules, criterion, lowrank, tol).run(points, pairs, max_iter)


class _Exchange:
    """The state of one exchange: the selection, its design and criterion value."""

    def __init__(self, blk, rules, criterion, lowrank, tol):
        self.blk, self.rules, self.criterion, self.lowrank, self.tol = (blk, rules, criterion,
                                                                        lowrank, tol)
        self.Q = blk.Q
        self.forced_w = (np.zeros(blk.n, bool) if rules.forced_w is None
                         else rules.forced_w.astype(bool))
        self.forced_v = (np.zeros(blk.m, bool) if rules.forced_v is None
                         else rules.forced_v.astype(bool))
        self.allowed = (np.ones(blk.n, bool) if rules.allowed_w is None
                        else rules.allowed_w.astype(bool))
        self.evals = 0

    def gain(self, kind, d_, sw, sv, idx, sign):
        blk, criterion, Q = self.blk, self.criterion, self.Q
        if not self.lowrank:
            return _scratch_gain(blk, sw, sv, idx, sign, criterion, Q, kind)
        return (_lowrank if kind == "point" else _pair_gain)(blk, d_, idx, sign, criterion, Q)

    def excursion(self, kind, out, removable):
        """Add the best of `out`, then remove the worst of ``removable(trial, added)``.

        Returns the new ``(sel_w, sel_v, design, value)`` when that improves the
        criterion, else None.
        """
        blk = self.blk
        g_add = self.gain(kind, self.d, self.sel_w, self.sel_v, out, +1)
        self.evals += len(out)
        i = out[int(np.argmax(g_add))]
        trial = (self.sel_w if kind == "point" else self.sel_v).copy()
        trial[i] = True
        tw, tv = (trial, self.sel_v) if kind == "point" else (self.sel_w, trial)
        cand = removable(trial, i)
        if not len(cand):
            return None
        g_rem = self.gain(kind, design(blk, tw * 1.0, tv * 1.0), tw, tv, cand, -1)
        self.evals += len(cand)
        trial[cand[int(np.argmax(g_rem))]] = False
        d_new = design(blk, tw * 1.0, tv * 1.0)
        v_new = criterion_value(d_new.S, self.criterion, self.Q)
        if v_new > self.value + self.tol * max(1.0, abs(self.value)):
            return tw, tv, d_new, v_new
        return None

    def removable_point(self, trial, i):
        inside = np.flatnonzero(trial)
        return inside[_removable(inside, self.blk, self.rules, self.forced_w) & (inside != i)]

    def removable_pair(self, trial, i):
        inside = np.flatnonzero(trial & ~self.forced_v)
        return inside[inside != i]

    def run(self, points, pairs, max_iter):
        blk = self.blk
        self.sel_w = np.zeros(blk.n, bool)
        self.sel_w[points] = True
        self.sel_v = np.zeros(blk.m, bool)
        self.sel_v[pairs] = True
        self.d = design(blk, self.sel_w * 1.0, self.sel_v * 1.0)
        self.value = criterion_value(self.d.S, self.criterion, self.Q)
        swaps = 0
        if not np.isfinite(self.value):
            return np.flatnonzero(self.sel_w), np.flatnonzero(self.sel_v), {
                "value": self.value, "swaps": 0, "evaluations": 0}
        for _ in range(max_iter):
            improved = False
            out = np.flatnonzero(~self.sel_w & self.allowed)
            step = self.excursion("point", out, self.removable_point) if len(out) else None
            if step is not None:
                self.sel_w, self.sel_v, self.d, self.value = step
                swaps += 1
                improved = True
            outv = np.flatnonzero(~self.sel_v)
            if len(outv) and self.sel_v.sum() > self.forced_v.sum():
                step = self.excursion("pair", outv, self.removable_pair)
                if step is not None:
                    self.sel_w, self.sel_v, self.d, self.value = step
                    swaps += 1
                    improved = True
            if not improved:
                break
        return np.flatnonzero(self.sel_w), np.flatnonzero(self.sel_v), {
            "value": float(self.value), "swaps": swaps, "evaluations": self.evals}


def _scratch_gain(blk, sel_w, sel_v, idx, sign, criterion, Q, kind="point"):
    """Reference: the criterion recomputed from all selected rows for every trial."""
    base = criterion_value(design(blk, sel_w * 1.0, sel_v * 1.0).S, criterion, Q)
    out = np.empty(len(idx))
    for k, i in enumerate(idx):
        tw, tv = sel_w.copy(), sel_v.copy()
        (tw if kind == "point" else tv)[i] = sign > 0
        out[k] = criterion_value(design(blk, tw * 1.0, tv * 1.0).S, criterion, Q) - base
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
