"""The flat-direction polish: an exact line search where the data barely see.

IPOPT stops once the gradient is at its noise floor; along a direction whose
singular value is below ``information.RANK_RTOL`` (e.g. the length scale of a
point-only campaign) that leaves the iterate wherever it happened to be. A
bounded line search along each such direction moves it to the true minimiser
on the segment inside the bounds, often a bound (which is then flagged).
"""

from __future__ import annotations

import numpy as np

from . import information

__all__ = ["polish_flat_directions"]


def polish_flat_directions(problem, x, data, lbx, ubx):
    """`x` moved to the minimiser along each flat direction, or None when there is none."""
    from scipy.optimize import minimize_scalar

    _, J = problem.evaluate(x, data)
    dec = information.decompose(J)
    if dec.null.shape[1] == 0:
        return None
    x = x.copy()
    for i in range(dec.null.shape[1]):
        v = dec.null[:, i] / np.max(np.abs(dec.null[:, i]))
        with np.errstate(divide="ignore", invalid="ignore"):
            t_up = np.where(v > 0, (ubx - x) / v, np.where(v < 0, (lbx - x) / v, np.inf))
            t_lo = np.where(v > 0, (lbx - x) / v, np.where(v < 0, (ubx - x) / v, -np.inf))
        a, b = float(np.max(t_lo)), float(np.min(t_up))
        if not (np.isfinite(a) and np.isfinite(b)) or b - a <= 0:
            continue
        best = minimize_scalar(lambda t, x=x, v=v: problem.cost(x + t * v, data), bounds=(a, b),
                               method="bounded", options={"xatol": 1e-9 * (b - a)})
        if best.fun <= problem.cost(x, data):
            x = np.clip(x + best.x * v, lbx, ubx)
    return x
