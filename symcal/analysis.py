"""Identifiability of the robot parameters from a campaign's Jacobian.

All figures refer to the robot parameters only: the sphere centres (nuisance
parameters) are eliminated by projecting the robot columns onto the orthogonal
complement of the sphere columns, ``J_r = (I - Q Q^T) J_robot`` with ``Q`` an
orthonormal basis of the sphere columns. ``J_r^T J_r`` is the Schur complement
of the sphere block in ``J^T J``: the information left on the robot
parameters once the spheres are estimated too.

Column scaling
--------------
``"norm"`` (default) divides every column by its Euclidean norm, so that the
singular values do not depend on the units. ``"range"`` multiplies every
column by the expected deviation range of its parameter (e.g. 1 mm and
0.1 deg), so that a singular value is the residual change, in sigmas, caused by
a typical error along that direction.

Numerical rank
--------------
A scaled singular value ``s_i`` counts towards the rank when
``s_i > RANK_RTOL * s_max``. :data:`RANK_RTOL` is 1e-4: a direction along
which a unit change moves the residuals 10,000 times less than along the best
one is, for 0.02 mm centring noise, below what any realistic campaign can
resolve.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RANK_RTOL", "eliminate_nuisance", "scale_columns", "spectrum", "solve_figures",
           "null_directions"]

RANK_RTOL = 1e-4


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


def scale_columns(J: np.ndarray, mode: str = "norm", ranges=None):
    """Scaled Jacobian and the scale of each column.

    Returns
    -------
    J_scaled : ndarray
    scale : ndarray, shape (n,)
        ``J_scaled = J * scale``.
    """
    if mode == "norm":
        norms = np.linalg.norm(J, axis=0)
        scale = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
    elif mode == "range":
        if ranges is None:
            raise ValueError("scaling 'range' needs the expected deviation ranges")
        scale = np.asarray(ranges, dtype=float)
    else:
        raise ValueError(f"unknown column scaling {mode!r}: use 'norm' or 'range'")
    return J * scale, scale


def spectrum(Js: np.ndarray, rtol: float = RANK_RTOL):
    """Singular values, numerical rank, condition number and right singular vectors."""
    if Js.size == 0 or not np.any(Js):
        n = Js.shape[1]
        return np.zeros(min(Js.shape)), 0, np.inf, np.eye(n)
    U, s, Vt = np.linalg.svd(Js, full_matrices=False)
    n = Js.shape[1]
    if len(s) < n:  # fewer residuals than parameters
        s = np.concatenate([s, np.zeros(n - len(s))])
        _, _, Vt = np.linalg.svd(np.vstack([Js, np.zeros((n - Js.shape[0], n))]))
    rank = int(np.sum(s > rtol * s[0]))
    cond = float(s[0] / s[rank - 1]) if rank else np.inf
    return s, rank, cond, Vt


def null_directions(s, Vt, rank, names, scale=None, top=8):
    """Directions beyond the numerical rank, as ``{name: weight}`` sorted by |weight|."""
    out = []
    for i in range(rank, len(s)):
        v = Vt[i]
        if scale is not None:  # back to parameter units, then normalise
            v = v * scale
            v = v / np.linalg.norm(v)
        if v[np.argmax(np.abs(v))] < 0:
            v = -v
        order = np.argsort(-np.abs(v))
        out.append({"singular_value": float(s[i]),
                    "direction": {names[j]: float(v[j]) for j in order[:top]}})
    return out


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
        sigma_posterior, unidentifiable, std ({name: float or None}), warnings``.
    """
    names = list(names)
    free_r = np.asarray(free[:n_identified], bool)
    cols = np.concatenate([np.flatnonzero(free_r), n_identified + np.flatnonzero(free[n_identified:])])
    J = J_file[:, cols]
    nr = int(free_r.sum())
    fnames = [n for n, f in zip(names, free_r) if f]
    Jr = eliminate_nuisance(J, nr)
    Js, scale = scale_columns(Jr, "norm")
    s, rank, cond, Vt = spectrum(Js)
    n_nuis = J.shape[1] - nr
    dof = n_used - rank - n_nuis
    sigma_post = float(np.sqrt(rss / dof)) if dof > 0 else float("nan")
    std = {n: None for n in names}
    warnings = []
    unident = null_directions(s, Vt, rank, fnames, scale)
    if nr:
        # Covariance on the identifiable subspace: pinv of the scaled information.
        inv_s2 = np.where(np.arange(len(s)) < rank, 1.0 / np.where(s > 0, s, 1.0) ** 2, 0.0)
        cov_s = (Vt.T * inv_s2) @ Vt
        cov = cov_s * np.outer(scale, scale) * (sigma_post ** 2 if np.isfinite(sigma_post) else 1.0)
        weak = np.zeros(nr, bool)
        for i in range(rank, len(s)):
            weak |= np.abs(Vt[i]) > 0.05
        for k, n in enumerate(fnames):
            std[n] = None if weak[k] else float(np.sqrt(max(cov[k, k], 0.0)))
    if rank < nr:
        desc = "; ".join(", ".join(f"{k} {v:+.2f}" for k, v in list(d["direction"].items())[:4])
                         for d in unident)
        warnings.append(f"rank deficient: rank {rank} of {nr} free parameters; "
                        f"unidentifiable direction(s): {desc}")
    return {"n_parameters": nr, "rank": rank, "condition_number": cond,
            "singular_values": [float(v) for v in s], "sigma_posterior": sigma_post,
            "unidentifiable": unident, "std": std, "warnings": warnings}
