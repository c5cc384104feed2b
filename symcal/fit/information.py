"""The information layer under solve, analyze and plan: Jacobian spectra, null spaces, covariance.

Everything here works on a weighted Jacobian ``J`` (rows: residuals in units
of their sigma; columns: parameters) and imports neither
:mod:`symcal.fit.identify` nor :mod:`symcal.analysis.identifiability`, which both stand on it.

Nuisance elimination
--------------------
The sphere (or socket) centres are nuisance parameters. Projecting the robot
columns onto the orthogonal complement of the nuisance columns,
``J_r = (I - Q Q^T) J_robot``, gives ``J_r^T J_r``: the Schur complement of
the nuisance block in ``J^T J``, the information left on the robot
parameters once the centres are estimated too.

Invisible parameters and the null space
---------------------------------------
A column that is zero to round-off (for example ``theta1`` once the free
sphere centres absorb it) is a null direction of its own, ``e_j``, and is
reported as "not seen by this campaign". The other ("live") columns are
scaled to unit norm, so that the numerical rank does not depend on units: a
scaled singular value counts towards the rank when ``s_i > RANK_RTOL *
s_max``. Their null vectors are mapped back to parameter units (mm, deg) and
orthonormalised there. The null basis therefore has exactly ``n - rank``
orthonormal columns ``v`` with ``J_r v ~ 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RANK_RTOL", "WEAK_RTOL", "ZERO_COLUMN_RTOL", "NULL_PARTICIPATION", "Decomposition",
           "eliminate_nuisance", "scale_columns", "spectrum", "decompose", "covariance",
           "null_directions", "solve_figures", "tool_position_std", "observability_indices"]

#: Scaled singular values below this fraction of the largest are not counted in the rank.
RANK_RTOL = 1e-4
#: A column whose norm is below this fraction of the largest is treated as zero.
ZERO_COLUMN_RTOL = 1e-9
#: Directions with ``RANK_RTOL < s_i / s_max < WEAK_RTOL`` are reported as weak.
WEAK_RTOL = 1e-2
#: A parameter whose unit vector has a component above this in the (scaled,
#: orthonormal) null space takes part in an unidentifiable direction: its
#: standard deviation is unbounded.
NULL_PARTICIPATION = 0.05


def eliminate_nuisance(J: np.ndarray, n_robot: int) -> np.ndarray:
    """Project the first `n_robot` columns onto the complement of the others.

    Parameters
    ----------
    J : ndarray, shape (m, n_robot + n_nuisance)

    Returns
    -------
    J_r : ndarray, shape (m, n_robot)
    """
    Jr, Jc = J[:, :n_robot], J[:, n_robot:]
    if Jc.shape[1] == 0:
        return Jr.copy()
    Q, R = np.linalg.qr(Jc)
    keep = np.abs(np.diag(R)) > 1e-12 * max(1.0, np.abs(R).max())
    Q = Q[:, keep]
    return Jr - Q @ (Q.T @ Jr)


def _live_columns(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norms = np.linalg.norm(J, axis=0)
    top = norms.max() if norms.size else 0.0
    return norms, (norms > ZERO_COLUMN_RTOL * top) if top > 0 else np.zeros(len(norms), bool)


def scale_columns(J: np.ndarray, mode: str = "norm", ranges=None):
    """Scaled Jacobian and the scale of each column.

    ``"norm"`` divides every column by its Euclidean norm; ``"range"``
    multiplies every column by the expected deviation range of its parameter.
    A column that is zero to round-off gets scale 0 (it stays zero instead of
    becoming unit noise).

    Returns
    -------
    J_scaled : ndarray
    scale : ndarray, shape (n,)
        ``J_scaled = J * scale``.
    """
    norms, live = _live_columns(J)
    if mode == "norm":
        scale = np.where(live, 1.0 / np.where(live, norms, 1.0), 0.0)
    elif mode == "range":
        if ranges is None:
            raise ValueError("scaling 'range' needs the expected deviation ranges")
        scale = np.where(live, np.asarray(ranges, dtype=float), 0.0)
    else:
        raise ValueError(f"unknown column scaling {mode!r}: use 'norm' or 'range'")
    return J * scale, scale


def spectrum(Js: np.ndarray, rtol: float = RANK_RTOL):
    """Singular values, numerical rank, condition number and right singular vectors of `Js`.

    Returns
    -------
    s : ndarray, shape (n,)
        Padded with zeros when ``Js`` has fewer rows than columns.
    rank : int
    cond : float
        ``s_max / s_rank`` (inf at rank 0).
    Vt : ndarray, shape (n, n)
    """
    n = Js.shape[1]
    if Js.size == 0 or not np.any(Js):
        return np.zeros(n), 0, np.inf, np.eye(n)
    if Js.shape[0] < n:  # fewer residuals than parameters
        Js = np.vstack([Js, np.zeros((n - Js.shape[0], n))])
    _, s, Vt = np.linalg.svd(Js, full_matrices=False)
    s = s[:n]
    rank = int(np.sum(s > rtol * s[0]))
    cond = float(s[0] / s[rank - 1]) if rank else np.inf
    return s, rank, cond, Vt


@dataclass(frozen=True)
class Decomposition:
    """What a Jacobian can and cannot identify.

    Attributes
    ----------
    s : ndarray, shape (n,)
        Singular values of the scaled live columns, then a zero per dead column.
    rank : int
    cond : float
        Condition number of the scaled Jacobian over its rank.
    Vt : ndarray, shape (n, n)
        Right singular vectors in scaled coordinates, rows in the order of `s`
        (a dead column's row is its unit vector).
    scale : ndarray, shape (n,)
        Column scale (0 for a dead column).
    dead : ndarray of bool, shape (n,)
        Columns that are zero to round-off: parameters the campaign does not see.
    null : ndarray, shape (n, n - rank)
        Orthonormal null basis in parameter units: first the unit vector of
        every dead column, then the live null directions.
    participation : ndarray, shape (n,)
        Norm of each parameter's unit vector projected on the scaled null
        space, in [0, 1] (1 for a dead column).
    """

    s: np.ndarray
    rank: int
    cond: float
    Vt: np.ndarray
    scale: np.ndarray
    dead: np.ndarray
    null: np.ndarray
    participation: np.ndarray

    @property
    def in_null(self) -> np.ndarray:
        """Parameters whose variance is unbounded (they take part in a null direction)."""
        return self.participation > NULL_PARTICIPATION


def decompose(J: np.ndarray, rtol: float = RANK_RTOL, mode: str = "norm", ranges=None
              ) -> Decomposition:
    """Rank, spectrum and null space of `J` with invisible columns handled on their own.

    Parameters
    ----------
    J : ndarray, shape (m, n)
        Weighted Jacobian, nuisance eliminated, in parameter units.
    rtol : float
        Relative rank tolerance on the scaled singular values.
    mode, ranges
        Column scaling, as in :func:`scale_columns`.
    """
    m, n = J.shape
    _, live = _live_columns(J)
    Js, scale = scale_columns(J, mode, ranges)
    L = np.flatnonzero(live)
    D = np.flatnonzero(~live)
    s_l, rank, cond, Vt_l = spectrum(Js[:, L], rtol)
    s = np.concatenate([s_l, np.zeros(len(D))])
    Vt = np.zeros((n, n))
    Vt[: len(L), L] = Vt_l
    Vt[len(L) + np.arange(len(D)), D] = 1.0
    # Live null vectors back to parameter units, orthonormalised there.
    live_null = np.zeros((n, len(L) - rank))
    if len(L) - rank:
        live_null[L] = Vt_l[rank:].T * scale[L][:, None]
        live_null, _ = np.linalg.qr(live_null)
        live_null = live_null * np.where(np.sum(live_null, axis=0) < 0, -1.0, 1.0)
    dead_null = np.zeros((n, len(D)))
    dead_null[D, np.arange(len(D))] = 1.0
    null = np.hstack([dead_null, live_null])
    part = np.zeros(n)
    part[L] = np.linalg.norm(Vt_l[rank:], axis=0) if len(L) - rank else 0.0
    part[D] = 1.0
    return Decomposition(s=s, rank=rank, cond=cond, Vt=Vt, scale=scale, dead=~live, null=null,
                         participation=part)


def null_directions(dec: Decomposition, names, top=None) -> list:
    """The null basis as ``[{singular_value, direction: {name: weight}, not_seen}]``.

    Weights are the components of a unit vector in parameter units, sorted by
    magnitude, the largest positive. A dead column gives ``{name: 1.0}`` with
    ``not_seen`` true.
    """
    out = []
    n_dead = int(dec.dead.sum())
    for i in range(dec.null.shape[1]):
        v = dec.null[:, i]
        if v[np.argmax(np.abs(v))] < 0:
            v = -v
        order = [j for j in np.argsort(-np.abs(v))[:top] if abs(v[j]) > 1e-12]
        out.append({"singular_value": 0.0 if i < n_dead else float(dec.s[dec.rank + i - n_dead]),
                    "direction": {names[j]: float(v[j]) for j in order},
                    "not_seen": bool(i < n_dead)})
    return out


def weak_directions(dec: Decomposition, names, rtol: float = WEAK_RTOL) -> list:
    """Identifiable but poorly determined directions (``s_i < rtol * s_max``), as
    :func:`null_directions` gives them."""
    out = []
    for i in range(dec.rank):
        if dec.s[i] >= rtol * dec.s[0]:
            continue
        v = dec.Vt[i] * dec.scale
        v = v / np.linalg.norm(v)
        if v[np.argmax(np.abs(v))] < 0:
            v = -v
        order = [j for j in np.argsort(-np.abs(v)) if abs(v[j]) > 1e-12]
        out.append({"singular_value": float(dec.s[i]),
                    "direction": {names[j]: float(v[j]) for j in order}, "not_seen": False})
    return out


def covariance(Jr: np.ndarray, rtol: float = RANK_RTOL):
    """Covariance of the parameters on the identifiable subspace.

    Parameters
    ----------
    Jr : ndarray, shape (m, n)
        Weighted Jacobian of the parameters (nuisance eliminated), so that the
        covariance is ``(Jr^T Jr)^+`` in the parameters' units squared.

    Returns
    -------
    cov : ndarray, shape (n, n)
        The pseudo-inverse truncated at the numerical rank (scaled columns);
        rows and columns of dead parameters are zero.
    dec : Decomposition
        Use ``dec.in_null`` for the parameters whose variance is unbounded.
    """
    dec = decompose(Jr, rtol)
    s = dec.s
    inv_s2 = np.where(np.arange(len(s)) < dec.rank, 1.0 / np.where(s > 0, s, 1.0) ** 2, 0.0)
    cov = ((dec.Vt.T * inv_s2) @ dec.Vt) * np.outer(dec.scale, dec.scale)
    return cov, dec


def tool_position_std(Jp: np.ndarray, cov: np.ndarray, dec: Decomposition, leak_rtol: float = 1e-6):
    """Predicted tool-position std per pose, None where it is unbounded.

    Parameters
    ----------
    Jp : ndarray, shape (n_poses, 3, n)
        Tool position Jacobian in parameter units [mm per mm or per deg].
    cov : ndarray, shape (n, n)
    dec : Decomposition
        The decomposition `cov` came from.

    Returns
    -------
    std : ndarray, shape (n_poses,), [mm]
        NaN where a null direction moves the tool (the std is unbounded).
    """
    var = np.einsum("mij,jk,mik->m", Jp, cov, Jp)
    std = np.sqrt(np.clip(var, 0, None))
    if dec.null.shape[1]:
        leak = np.linalg.norm(Jp @ dec.null, axis=(1, 2))
        size = np.maximum(np.linalg.norm(Jp, axis=(1, 2)), 1e-300)
        std = np.where(leak > leak_rtol * size, np.nan, std)
    return std


def solve_figures(J_file: np.ndarray, names, free, n_identified: int, rss: float, n_used: int):
    """Rank, condition number and standard deviations at a solution.

    Parameters
    ----------
    J_file : ndarray, shape (m, n_identified + n_nuisance)
        Jacobian of the weighted residuals [1/mm, 1/deg for robot columns].
    names : list of str
        The identified parameter names.
    free : ndarray of bool, shape (n_identified + n_nuisance,)
        Columns not held at a bound.
    rss : float
        Weighted residual sum of squares at the solution.
    n_used : int
        Number of residuals actually used (rejected rows excluded).

    Returns
    -------
    dict
        ``n_parameters, rank, condition_number, singular_values,
        sigma_posterior, std_scale, unidentifiable, std ({name: float or
        None}), warnings, covariance`` (``{names, matrix}`` of the free
        parameters, NaN in rows and columns of unidentifiable ones).
    """
    names = list(names)
    free_r = np.asarray(free[:n_identified], bool)
    cols = np.concatenate([np.flatnonzero(free_r), n_identified + np.flatnonzero(free[n_identified:])])
    J = J_file[:, cols]
    nr = int(free_r.sum())
    fnames = [n for n, f in zip(names, free_r) if f]
    Jr = eliminate_nuisance(J, nr)
    cov, dec = covariance(Jr)
    n_nuis = J.shape[1] - nr
    dof = n_used - dec.rank - n_nuis
    sigma_post = float(np.sqrt(rss / dof)) if dof > 0 else float("nan")
    # The a-posteriori rule max(1, sigma_0): residuals larger than the sigmas
    # widen the covariance; residuals smaller than them never shrink it below
    # what the stated sigmas give (they mean wrong units or too large a sigma,
    # not a better robot).
    std_scale = max(1.0, sigma_post) if np.isfinite(sigma_post) else 1.0
    cov = cov * std_scale ** 2
    std = {n: None for n in names}
    warnings = []
    unident = null_directions(dec, fnames)
    for k, n in enumerate(fnames):
        std[n] = None if dec.in_null[k] else float(np.sqrt(max(cov[k, k], 0.0)))
    named = np.where(dec.in_null[:, None] | dec.in_null[None, :], np.nan, cov)
    if dec.rank < nr:
        warnings.append(f"rank deficient: rank {dec.rank} of {nr} free parameters; "
                        "unidentifiable direction(s): " + describe_null(unident))
    return {"n_parameters": nr, "rank": dec.rank, "condition_number": dec.cond,
            "singular_values": [float(v) for v in dec.s], "sigma_posterior": sigma_post,
            "std_scale": std_scale,
            "dof": int(dof), "unidentifiable": unident, "std": std, "warnings": warnings,
            "covariance": {"names": fnames, "unit": "mm and deg, squared and mixed",
                           "matrix": named.tolist()}}


def describe_null(directions: list, top: int = 4) -> str:
    """One line for a list of null directions: ``"theta1 (not seen); a2 +0.68, d4 +0.72"``."""
    parts = []
    for d in directions:
        if d.get("not_seen"):
            parts.append(f"{next(iter(d['direction']))} (not seen by this campaign)")
        else:
            parts.append(", ".join(f"{k} {v:+.2f}" for k, v in list(d["direction"].items())[:top]))
    return "; ".join(parts)


# -- observability indices ------------------------------------------------------------
def observability_indices(s, m: int) -> dict:
    """The five classical observability indices from the singular values of J.

    Parameters
    ----------
    s : array_like, shape (n,)
        Singular values of the (scaled) identification Jacobian, which has
        ``m`` rows and ``n`` columns (not of ``J^T J``).
    m : int
        Number of residuals (rows of J).

    Returns
    -------
    dict
        ``O1``: Borm & Menq (1991), ``(s_1 s_2 ... s_n)^(1/n) / sqrt(m)``, the
        geometric mean of the singular values per measurement (volume of the
        output ellipsoid); scales like J.
        ``O2``: Driels & Pathre (1990), ``s_min / s_max``, the inverse condition
        number; invariant to a global scale of J.
        ``O3``: Nahvi & Hollerbach (1996), ``s_min``, the minimum singular value.
        ``O4``: Nahvi & Hollerbach (1996), noise amplification index,
        ``s_min^2 / s_max``.
        ``O5``: Sun & Hollerbach (2008), ``1 / sum(1 / s_i)``, the reciprocal
        of the sum of the error-ellipsoid semi-axes (A-optimality).
        All are 0 when J is rank deficient (s_min = 0).
    """
    s = np.asarray(s, dtype=float)
    n = len(s)
    if n == 0 or s[0] <= 0:
        return {f"O{k}": 0.0 for k in range(1, 6)}
    smin, smax = float(s[-1]), float(s[0])
    with np.errstate(divide="ignore"):
        o1 = float(np.exp(np.mean(np.log(s)))) / np.sqrt(m) if smin > 0 else 0.0
        o5 = float(1.0 / np.sum(1.0 / s)) if smin > 0 else 0.0
    return {"O1": o1, "O2": smin / smax, "O3": smin, "O4": smin ** 2 / smax, "O5": o5}
