"""The Schur complement of a weighted design, the criteria and their gradients (see :mod:`.design`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .blocks import Blocks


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
    G, p, r = blk.n_groups, blk.p, blk.B.shape[2]
    BB = np.einsum("i,ikr,iks->irs", w, blk.B, blk.B)
    BA = np.einsum("i,ikr,ikp->irp", w, blk.B, blk.A)
    M22 = np.zeros((G, r, r))
    M21 = np.zeros((G, r, p))
    np.add.at(M22, blk.group, BB)
    np.add.at(M21, blk.group, BA)
    return M22, M21


def design(blk: Blocks, w, v) -> Design:
    """:class:`Design` of weights `w` (points) and `v` (pairs)."""
    w, v = np.asarray(w, float), np.asarray(v, float)
    iw, iv = np.flatnonzero(w), np.flatnonzero(v)  # sparse designs cost their rows only
    if len(iw) < len(w) or len(iv) < len(v):
        blk, w, v = blk.take(iw, iv), w[iw], v[iv]
    M11 = np.einsum("i,ikp,ikq->pq", w, blk.A, blk.A) + np.einsum("j,jp,jq->pq", v, blk.a, blk.a)
    if blk.prior is not None:  # constant in the weights: the line search's mixtures keep it
        M11 = M11 + blk.prior
    M22, M21 = _group_sums(blk, w)
    return _finish(M11, M22, M21, blk.coupling)


def _finish(M11, M22, M21, coupling=None) -> Design:
    """The Schur complement from the block sums; `coupling` (3G, 3G) joins the groups'
    centres (see :class:`Blocks`), which are then eliminated together."""
    G, r = M22.shape[0], M22.shape[1]
    if coupling is None:
        M22inv = np.zeros_like(M22)
        for g in range(G):
            if np.trace(M22[g]) > 0:
                M22inv[g] = np.linalg.pinv(M22[g], rcond=1e-12, hermitian=True)
        H = M22inv @ M21
    else:
        full = coupling.copy()
        for g in range(G):
            full[g * r:(g + 1) * r, g * r:(g + 1) * r] += M22[g]
        # a group without rows keeps a free centre: a vanishing ridge makes that exact limit
        # (the spacings to it then carry nothing) computable
        full += 1e-10 * max(float(np.max(np.diag(full))), 1e-300) * np.eye(G * r)
        inv = np.linalg.inv(full)
        H = (inv @ M21.reshape(G * r, -1)).reshape(G, r, -1)
        M22inv = np.stack([inv[g * r:(g + 1) * r, g * r:(g + 1) * r] for g in range(G)])
    S = M11 - np.einsum("grp,grq->pq", M21, H)
    S = 0.5 * (S + S.T)
    d = Design(S, M22, M21, H, M22inv)
    d.extra["M11"] = M11
    d.extra["coupling"] = coupling
    return d


def mask(n: int, idx) -> np.ndarray:
    """The 0/1 weights of a design that takes the candidates `idx` of `n`."""
    m = np.zeros(n)
    m[np.asarray(idx, int)] = 1.0
    return m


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
    """C_i = A_i - B_i H_g, shape (n, rows, p)."""
    return blk.A - np.einsum("ikr,irp->ikp", blk.B, d.H[blk.group])


def gradient(blk: Blocks, d: Design, criterion: str, Q=None):
    """(df/dw (n,), df/dv (m,)) at design `d`."""
    Gm = _criterion_gradient_matrix(d.S, criterion, Q)
    C = eliminated(blk, d)
    gw = np.einsum("ikp,pq,ikq->i", C, Gm, C)
    gv = np.einsum("jp,pq,jq->j", blk.a, Gm, blk.a)
    return gw, gv


