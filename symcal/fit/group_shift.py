"""The shift score of :mod:`symcal.fit.groups`: a step in recording order, within a group
(a socket, a sphere) or common to a plate position's sockets, scored against rows that
drift as AR(1) in recording order (its null, simulated)."""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["MIN_SEGMENT", "NULL_DRAWS", "common_shift_statistic", "lag1_correlation",
           "shift_statistic"]

#: Draws of the shift statistic's null (:func:`_null_shift`), for each group size.
NULL_DRAWS = 4000
#: The shortest segment of a split in recording order [rows].
MIN_SEGMENT = 5


def shift_statistic(e, min_segment: int = MIN_SEGMENT) -> float:
    """The largest mean shift between the rows before and after a split in recording order.

    For a split before row ``k`` (both segments at least `min_segment` rows), the squared
    size of the step ``1[i >= k]`` in the residuals about their mean, ``|s'^T e'|^2 /
    |s'|^2``, over the variance per coordinate left after it: a chi-square with `dim` dof
    at each split for independent rows; the maximum over the splits is returned.

    Parameters
    ----------
    e : array_like, shape (n, dim), [mm]
        A group's residuals in recording order.
    """
    return float(_shift_max(np.asarray(e, float)[None], min_segment)[0])


def common_shift_statistic(es, min_segment: int = MIN_SEGMENT) -> float:
    """:func:`shift_statistic` of a plate position: one step, the same vector in every socket.

    A plate is rigid: when it slips, its sockets move together, by one vector ``d``. Each
    socket ``g`` gets its own split ``k_g`` (its rows are recorded at other times), and the
    step ``d`` is common: its least-squares size ``|sum_g c_g|^2 / sum_g w_g`` (``c_g`` the
    contrast of socket g's centred rows at its split, ``w_g = k_g (n_g - k_g) / n_g``), over
    the variance per coordinate left after it. The splits are chosen by coordinate ascent from
    each socket's own best split (exact for one socket, where this is
    :func:`shift_statistic`). Against the sum of the sockets' own statistics, a common step
    has `dim` dof instead of ``dim`` per socket, so a slip stands out from fewer chances.

    Parameters
    ----------
    es : sequence of array_like, each shape (n_g, dim), [mm]
        The residuals of the position's sockets, each in recording order.
    """
    t = _common_shift_max([np.asarray(e, float)[None] for e in es], min_segment)
    return float(t[0]) if len(t) else 0.0


def _contrasts(E, min_segment):
    """Of (draws, n, dim) residual sets: the contrast of each split (draws, splits, dim),
    its weight ``k (n - k) / n`` (splits,) and the centred sum of squares (draws,)."""
    m, n, dim = E.shape
    k = np.arange(min_segment, n - min_segment + 1)
    E = E - E.mean(1, keepdims=True)
    after = np.cumsum(E[:, ::-1], 1)[:, ::-1]  # after[:, i] = sum of rows i..n-1
    return after[:, k], k * (n - k) / n, np.sum(E ** 2, (1, 2))


def _shift_max(E, min_segment: int = MIN_SEGMENT) -> np.ndarray:
    """:func:`shift_statistic` of each of `E`'s (draws, n, dim) residual sets, by cumulative
    sums (the step's contrast with the centred rows is the sum of the rows after it)."""
    m, n, dim = E.shape
    if n - 2 * min_segment + 1 <= 0 or n < 4:
        return np.zeros(m)
    C, w, ss = _contrasts(E, min_segment)
    between = np.sum(C ** 2, 2) / w
    within = (ss[:, None] - between) / (dim * (n - 2))
    return np.max(between / np.maximum(within, 1e-300), 1)


#: Sweeps of :func:`_common_shift_max`'s coordinate ascent over the sockets' splits.
COMMON_SWEEPS = 4


def _common_shift_max(Es, min_segment: int = MIN_SEGMENT) -> np.ndarray:
    """:func:`common_shift_statistic` of each draw of the sockets' residual sets `Es` (a list
    of (draws, n_g, dim) arrays)."""
    Es = [E for E in Es if E.shape[1] - 2 * min_segment + 1 > 0 and E.shape[1] >= 4]
    if not Es:
        return np.zeros(0)
    if len(Es) == 1:
        return _shift_max(Es[0], min_segment)
    parts = [_contrasts(E, min_segment) for E in Es]
    m, dim = Es[0].shape[0], Es[0].shape[2]
    rows = np.arange(m)
    split = [np.argmax(np.sum(C ** 2, 2) / w, 1) for C, w, _ in parts]  # each socket's own

    def totals(skip):
        c = sum(p[0][rows, split[h]] for h, p in enumerate(parts) if h != skip)
        return c, sum(p[1][split[h]] for h, p in enumerate(parts) if h != skip)

    for _ in range(COMMON_SWEEPS):
        for g, (C, w, _) in enumerate(parts):
            c, v = totals(g)
            split[g] = np.argmax(np.sum((c[:, None] + C) ** 2, 2) / (v[:, None] + w), 1)
    c, v = totals(None)
    between = np.sum(c ** 2, 1) / v
    n = sum(E.shape[1] for E in Es)
    within = (sum(p[2] for p in parts) - between) / (dim * (n - len(Es) - 1))
    return between / np.maximum(within, 1e-300)


def lag1_correlation(e) -> float:
    """The lag-1 autocorrelation of a group's residuals in recording order (about their mean,
    pooled over the coordinates)."""
    e = np.asarray(e, float)
    e = e - e.mean(0)
    den = float(np.sum(e * e))
    return float(np.sum(e[1:] * e[:-1]) / den) if den > 0 and len(e) > 2 else 0.0


def _null_shift(n: int, dim: int, rho: float, draws: int = NULL_DRAWS) -> np.ndarray:
    """Sorted :func:`shift_statistic` of `draws` residual sets of `n` rows whose coordinates
    are stationary AR(1) in recording order with lag-1 correlation `rho` (fewer draws for
    large groups: at most ``2e7`` numbers)."""
    return _null_common((int(n),), int(dim), int(round(100 * rho)), int(draws))


def _null_common_shift(sizes, dim: int, rho: float, draws: int = NULL_DRAWS) -> np.ndarray:
    """Sorted :func:`common_shift_statistic` of `draws` positions whose sockets have `sizes`
    rows, each socket's coordinates stationary AR(1) in recording order with lag-1
    correlation `rho`, independent of the others'."""
    return _null_common(tuple(int(n) for n in sizes), int(dim), int(round(100 * rho)),
                        int(draws))


@functools.lru_cache(maxsize=512)
def _null_common(sizes, dim, rho_pct, draws):
    from scipy.signal import lfilter

    rho = rho_pct / 100.0
    m = int(max(50, min(draws, 2e7 // max(sum(sizes) * dim, 1))))
    # the same null every run (one socket: the seed of the earlier single-group null)
    rng = np.random.default_rng([sizes[0], dim, rho_pct, draws] if len(sizes) == 1
                                else [*sizes, dim, rho_pct, draws])
    s = np.sqrt(1.0 - rho ** 2)
    Es = []
    for n in sizes:
        w = rng.standard_normal((m, n, dim))
        w[:, 0] /= s  # a stationary start
        Es.append(lfilter([s], [1.0, -rho], w, axis=1))
    return np.sort(_common_shift_max(Es))


def _normal_score(t: float, null: np.ndarray) -> float:
    """The standard-normal quantile of `t`'s upper-tail probability under the sorted `null`
    draws; beyond the top tenth of them, an exponential tail fitted to it (a maximum of
    chi-squares has one), so that scores are finite and ordered far out."""
    from scipy.stats import norm

    m = len(null)
    q = null[int(0.9 * m)]
    if t > q:
        top = null[null > q]
        p = 0.1 * np.exp(-(t - q) / max(float(np.mean(top - q)) if len(top) else 1.0, 1e-12))
    else:
        p = (m - np.searchsorted(null, t, side="right") + 1) / (m + 1)
    return float(norm.isf(max(p, 1e-300)))


def _shift_scores(units: dict, shift: dict) -> np.ndarray:
    """Each unit's shift score: the normal score of its shift statistic (a group's own; a
    position's, one step common to its sockets: :func:`common_shift_statistic`) under
    independent AR(1) rows at the units' pooled lag-1 correlation (the median over the
    groups, clipped to [0, 0.9]: the part of the model error that drifts in recording order,
    shared by the arm's groups, is not a move)."""
    rho = float(np.clip(np.median([lag1_correlation(shift[g][4]) for u in units.values()
                                   for g in u]), 0.0, 0.9))
    out = []
    for name, groups in units.items():
        es = [shift[g][4] for g in groups]
        t = common_shift_statistic(es)
        null = _null_common_shift([len(e) for e in es], es[0].shape[1], rho)
        out.append(_normal_score(t, null) if len(null) else -np.inf)
    return np.array(out)
