"""Robust rounds: outlier rejection, and the contact sigma the residuals show.

Both read a converged solve and decide about the rows: which to drop before
the next round, and how scattered the contact rows really are.
"""

from __future__ import annotations

import numpy as np

from ..measurements.campaign import MIN_CONTACT_ROWS, MIN_POINT_ROWS
from ..measurements.centres import _DIM
from . import evidence

__all__ = ["reject_rows", "tracker_inliers", "contact_sigma", "MIN_TRACKER_ROWS"]

#: A tracker station or target keeps at least this many rows (3 fix a frame).
MIN_TRACKER_ROWS = 3


def reject_rows(problem, x, data_all, keep, options) -> list:
    """Rows to reject given the current solution (indices into the campaign).

    `data_all` is the packed data with every row kept (the rejected rows are
    judged too, so that a row can be judged an outlier only once).
    """
    from scipy.special import chdtri  # chi-square inverse survival; scipy.stats imports slowly

    lay = problem.layout
    res, _ = problem.evaluate(x, data_all)
    new = []
    # Sphere and socket rows are judged against the robust scale of their own
    # group (some sockets are seated less repeatably than others), distance
    # pairs against all pairs.
    alpha = {"point": options.outlier_alpha, "contact": options.outlier_alpha_contact}
    stats = [(np.sum(res[k][lay.pos[g]] ** 2, axis=1), _DIM[k], rows[:, None], alpha[k])
             for g, (k, rows) in enumerate(zip(lay.group_kind, lay.group_rows))]
    stats.append((res["distance"] ** 2, 1, lay.pairs, options.outlier_alpha))
    for stat, dof, rows, a in stats:
        if len(stat) == 0:
            continue
        kept = np.all(keep[rows], axis=1)
        if kept.sum() < 5:
            continue
        robust = np.median(stat[kept]) / chdtri(dof, 0.5)
        scale = max(robust, 1.0)  # in units of the prior sigma
        bad = np.flatnonzero(kept & (stat / scale > chdtri(dof, a)))
        new += [int(i) for b in bad for i in np.atleast_1d(rows[b])]
    return _leave_enough(lay, new, keep)


def _leave_enough(lay, new, keep) -> list:
    """`new` without the rows that would leave a sphere or socket group too few."""
    c = lay.campaign
    out = []
    least = {"point": MIN_POINT_ROWS, "contact": MIN_CONTACT_ROWS + 1}
    remaining = {g: int(np.sum(keep[rows])) for g, rows in zip(lay.groups, lay.group_rows)}
    for i in sorted(new):
        kind = c.kind[i]
        if kind in least:
            g = c.group[i]
            if remaining[g] <= least[kind]:
                continue
            remaining[g] -= 1
        out.append(i)
    return out


def tracker_inliers(problem, x, data_all, keep, options):
    """The tracker rows to keep at `x` (a mask over ``layout.tracker.rows``), or None.

    Every tracker row is judged (a rejected row may come back once the fit no longer leans
    on an outlier): its chi-square (3 or 6 dof) is improbable at ``outlier_alpha`` against
    a robust scale of the kept rows (never below the stated sigmas); a station or a target
    keeps at least :data:`MIN_TRACKER_ROWS` rows.
    """
    from scipy.special import chdtri

    tl = problem.layout.tracker
    if not tl.groups:
        return None
    res, _ = problem.evaluate(x, data_all)
    rows, stat, dof = tl.row_chi2(problem.layout.stack(res))
    kept = keep[rows]
    scale = max(1.0, float(np.median(stat[kept] / chdtri(dof[kept], 0.5)))) if kept.any() else 1.0
    bad = np.flatnonzero(stat / scale > chdtri(dof, options.outlier_alpha))
    station, target = tl.campaign.station_target(rows)
    out = np.ones(len(rows), bool)
    for i in bad[np.argsort(-stat[bad])]:
        out[i] = False
        if min(out[station == station[i]].sum(), out[target == target[i]].sum()) \
                < MIN_TRACKER_ROWS:
            out[i] = True
    mask = np.ones(len(tl.rows), bool)
    mask[np.searchsorted(tl.rows, rows)] = out
    return mask


def contact_sigma(problem, x, data, keep, sigma) -> float:
    """The contact sigma [mm] the contact residuals show (variance-component estimate).

    ``sqrt(sum r^2 / redundancy)`` over the kept contact rows, where the
    redundancy is the sum of ``1 - h_ii`` over their residuals, ``h_ii`` the
    diagonal of the hat matrix ``J (J^T J + P)^-1 J^T`` with the prior
    precision ``P``: the share of the residual degrees of freedom that the
    contact rows hold, after the parameters, the socket centres and the
    prior have taken theirs.
    """
    lay = problem.layout
    res, J = problem.evaluate(x, data)
    kept = np.repeat(keep[lay.contact_rows], 3)
    rows = lay.row0["contact"] + np.flatnonzero(kept)
    S = np.linalg.pinv(J.T @ J + np.diag(data["prior"]), rcond=1e-12, hermitian=True)
    shown = evidence.variance_component(J[rows], S, (res["contact"].ravel() * sigma)[kept])
    return sigma if shown is None else shown
