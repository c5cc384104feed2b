"""Base parameters: a maximal identifiable set, and how the others regroup onto it.

Pivoted QR and the SVD's null space of the robot Jacobian (the nuisance
centres eliminated), with the conventional choice of which of two equivalent
parameters is kept (:data:`KIND_PREFERENCE`).
"""

from __future__ import annotations

import numpy as np

from ..fit.information import RANK_RTOL, ZERO_COLUMN_RTOL, scale_columns, spectrum

__all__ = ["KIND_PREFERENCE", "base_parameters"]


# -- base parameters -----------------------------------------------------------------
#: Preference order of parameter kinds when choosing which of two equivalent
#: parameters is kept: lengths and angles of the DH core first, beta last, so
#: the conventional choice comes out (d2 redundant for parallel joints 2 and 3,
#: beta redundant elsewhere).
KIND_PREFERENCE = ("theta", "a", "alpha", "d", "beta")


def _preference_order(names):
    """Most preferred first: the MDH kinds in :data:`KIND_PREFERENCE`, then the joint-error
    terms (a geometric parameter is kept before a term it cannot be told from)."""
    import re
    from ..kinematics.model import parse_term

    def key(i):
        t = parse_term(names[i])
        if t is not None:
            return (len(KIND_PREFERENCE), -t[2], -t[0])
        kind, idx = re.match(r"^([a-z]+)(\d+)$", names[i]).groups()
        return (KIND_PREFERENCE.index(kind), -int(idx))
    return sorted(range(len(names)), key=key)


def base_parameters(Jr: np.ndarray, names, rtol: float = RANK_RTOL):
    """An identifiable (base) set of parameters and the regrouping of the others.

    Parameters
    ----------
    Jr : ndarray, shape (m, n)
        Robot-parameter Jacobian with the nuisance parameters eliminated, in
        parameter units (per mm, per deg).
    names : list of str

    Returns
    -------
    dict
        ``base``: names of a maximal identifiable set; ``redundant``:
        ``{name: {base_name: coefficient}}``: the effect of a unit change of
        ``name`` equals that of the listed combination of base parameters
        (base unit per unit of ``name``), empty for a parameter with no effect
        at all; ``fit_residual``: ``{name: relative residual}`` of that
        regrouping (0 for an exact dependency, small for a near one such as
        the length scale of a point-only campaign); ``qr_rank`` and
        ``qr_order``: the rank and pivot order of QR with column pivoting
        (``scipy.linalg.qr(..., pivoting=True)``) on the unit-norm columns.

    Notes
    -----
    The number of redundant parameters is the dimension ``k`` of the
    numerical null space (singular values below ``rtol * s_max``). Which ones
    are called redundant follows the convention of :data:`KIND_PREFERENCE`:
    going from the least preferred parameter (``beta``, then ``d``, ..., and
    within a kind from joint 1 up), a parameter is marked redundant when it
    takes part in the null space (in parameter units its weight in some null
    vector is at least half that vector's largest) and is independent of the
    rows already chosen. With
    ``k`` chosen, the null space is expressible through them, so the remaining
    parameters form a base set. This gives d2 (parallel joints 2 and 3), beta
    elsewhere, and theta1, d1 when the sphere centres are free.
    """
    from scipy.linalg import qr

    names = list(names)
    n = len(names)
    Js, scale = scale_columns(Jr, "norm")
    if Js.size == 0 or not np.any(Js):
        return {"base": [], "redundant": {nm: {} for nm in names}, "fit_residual": {},
                "qr_rank": 0, "qr_order": []}
    _, R, piv = qr(Js, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    qr_rank = int(np.sum(d > rtol * d[0]))
    s, rank, _, Vt = spectrum(Js, rtol)
    N = Vt[rank:].T  # (n, k) null basis in scaled coordinates
    k = N.shape[1]
    # Participation of each parameter in the null space, in parameter units
    # (each null vector normalised), for the eligibility test.
    Np = N * np.where(scale > 0, scale, 1.0)[:, None]
    Np /= np.maximum(np.abs(Np).max(axis=0, keepdims=True), 1e-300)
    weight = np.abs(Np).max(axis=1) if k else np.zeros(n)
    red = _choose_redundant(N, weight, names, k)
    chosen = [j for j in range(n) if j not in red]
    redundant, fit = _regroup(Jr, names, chosen, red)
    return {"base": [names[j] for j in chosen], "redundant": redundant, "fit_residual": fit,
            "qr_rank": qr_rank, "qr_order": [names[j] for j in piv]}


def _choose_redundant(N, weight, names, k) -> list:
    """`k` parameters to call redundant, least preferred first (see :func:`base_parameters`)."""
    red = []
    for threshold in (0.5, 0.1, 0.0):  # relax only if the conventional pass falls short
        for j in reversed(_preference_order(names)):
            if len(red) == k:
                break
            if j in red or weight[j] < threshold or (threshold == 0.0 and weight[j] == 0):
                continue
            if np.linalg.matrix_rank(N[red + [j]], tol=1e-8) == len(red) + 1:
                red.append(j)
    return red


def _regroup(Jr, names, chosen, red):
    """Each redundant column as a combination of the base columns, and the fit's residual."""
    redundant, fit = {}, {}
    B = Jr[:, chosen]
    for j in sorted(red):
        col = Jr[:, j]
        if np.linalg.norm(col) <= ZERO_COLUMN_RTOL * np.abs(Jr).max() * np.sqrt(len(col)):
            redundant[names[j]] = {}
            fit[names[j]] = 0.0
            continue
        coef, *_ = np.linalg.lstsq(B, col, rcond=None)
        contrib = np.abs(coef) * np.linalg.norm(B, axis=0)
        order = np.argsort(-contrib)
        keep = contrib > 1e-6 * np.linalg.norm(col)
        redundant[names[j]] = {names[chosen[i]]: float(coef[i]) for i in order if keep[i]}
        fit[names[j]] = float(np.linalg.norm(B @ coef - col) / np.linalg.norm(col))
    return redundant, fit
