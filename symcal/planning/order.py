"""The execution order of a plan: sphere by sphere from home, the nearest pose next."""

from __future__ import annotations

import numpy as np

__all__ = ["order_rows"]


# -- execution order -------------------------------------------------------------------
def order_rows(q: np.ndarray, start=None) -> np.ndarray:
    """Nearest neighbour then 2-opt in joint space [deg]: an order with short joint motion."""
    n = len(q)
    if n <= 2:
        return np.arange(n)
    Dm = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=2)
    first = 0 if start is None else int(np.argmin(np.linalg.norm(q - start, axis=1)))
    route, left = [first], set(range(n)) - {first}
    while left:
        last = route[-1]
        nxt = min(left, key=lambda j: Dm[last, j])
        route.append(nxt)
        left.remove(nxt)
    route = np.array(route)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            a, b = route[i - 1], route[i]
            c, d = route[i:][1:], np.append(route[i + 2:], -1)
            # reversing route[i..k] for every k at once (open path: no edge after the end)
            nd = np.where(d >= 0, Dm[b, np.maximum(d, 0)], 0.0)
            old = Dm[a, b] + np.where(d >= 0, Dm[c, np.maximum(d, 0)], 0.0)
            new = Dm[a, c] + nd
            k = int(np.argmax(old - new))
            if old[k] - new[k] > 1e-9:
                route[i: i + k + 2] = route[i: i + k + 2][::-1]
                improved = True
    return route


def _path_length(q):
    return float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1))) if len(q) > 1 else 0.0


def _order(cands, cs, keep, new_pts, new_prs):
    """The execution order: sphere by sphere from home, nearest pose next, then the pairs."""
    home = np.asarray(cs.q_home, float)
    if len(home) != cands.q.shape[1]:  # a 6R home for another arm: the middle of the ranges
        home = np.nanmedian(cands.q, axis=0)
    ordered, pos = [], home
    total_motion = 0.0
    for g in keep:
        rows = new_pts[cands.group[new_pts] == g]
        if len(rows) == 0:
            continue
        r = rows[order_rows(cands.q[rows], pos)]
        total_motion += _path_length(np.vstack([pos[None], cands.q[r]]))
        ordered.append(r)
        pos = cands.q[r[-1]]
    ordered = np.concatenate(ordered) if ordered else np.zeros(0, int)
    if len(new_prs):
        new_prs = new_prs[order_rows(cands.pair_q1[new_prs], pos)]
    return ordered, new_prs, total_motion
