"""Contact errors correlated within a socket: generalised least squares, their sizes by the evidence.

A ball seated in one socket from many arm configurations leaves residuals
that are not independent. What the geometric model does not describe
(compliance it has no term for, gear errors, a seating that depends on the
approach) changes smoothly with the joint angles. Rows of one socket recorded
from nearby configurations err alike. Treated as independent, those rows
claim more information than they hold. Two things go wrong then. The fit
chases each socket's smooth structure with the arm's parameters, which it
then carries to every other place the arm goes. And the standard deviations
are too small.

``--errors correlated`` models the contact errors of each socket, per
coordinate, as

    cov(e_i, e_j) = sigma^2 delta_ij + [H K H]_ij,
    K_ij = a^2 exp(-|q_i - q_j|^2 / (2 l^2)),

white noise of sd ``sigma`` [mm] plus a Gaussian process over the joint angles
``q`` [rad], of amplitude ``a`` [mm] and length scale ``l`` [rad]. ``H`` removes
each socket's mean from the process: a constant offset of a socket is its
centre's, which the fit estimates anyway. Without ``H`` the process could move
a socket's apparent centre and slip past the spacing constraint.

``(sigma, a, l)`` are those that maximise the Laplace evidence of the
linearised fit (the marginal likelihood of the whitened residuals, the prior
and the socket centres integrated out; :func:`log_evidence`). ``a = 0`` is the
independent model, so the evidence can also choose that. The search starts on
a grid of length scales, refined by a bounded 1-D search; at each length the two
sizes by Fisher scoring of the evidence (restricted maximum likelihood of two
variance components). Then Gauss-Newton steps of
the generalised least squares run from the independent fit's answer. The
prior widths stay as the evidence loop chose them. Nothing here was tuned on
a robot; the grid only starts the search.

The covariance of the result is that of the generalised fit (its whitened
Jacobian), so the standard deviations count the correlation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

__all__ = ["ErrorModel", "socket_blocks", "fit_correlated", "log_evidence", "MAX_STEPS"]

#: The length scales [rad] the search for ``l`` starts from (refined between the best one's
#: neighbours); at each, the two sizes start where the last length's ended (first: half the
#: independent fit's mean square each).
START_LENGTHS = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0)
#: Gauss-Newton steps of the generalised least squares at most; they stop earlier when a
#: step changes no deviation by more than 1e-3 of its std.
MAX_STEPS = 5
#: Fisher-scoring steps at most for the two sizes at one length scale.
MAX_SIZE_ITER = 50


@dataclass(frozen=True)
class ErrorModel:
    """The correlated error model the evidence chose.

    Attributes
    ----------
    sigma_mm, amplitude_mm : float
        White noise sd and process amplitude per coordinate [mm].
    length_rad : float
        Length scale of the process over the joint angles [rad].
    log_evidence, log_evidence_independent : float
        Laplace log evidence at the chosen sizes and at the best independent model
        (``a = 0``), up to one constant.
    steps : int
        Gauss-Newton steps taken.
    """

    sigma_mm: float
    amplitude_mm: float
    length_rad: float
    log_evidence: float
    log_evidence_independent: float
    steps: int

    def as_dict(self) -> dict:
        return {"model": "correlated within a socket", "sigma_mm": self.sigma_mm,
                "amplitude_mm": self.amplitude_mm, "length_rad": self.length_rad,
                "log_evidence": self.log_evidence,
                "log_evidence_independent": self.log_evidence_independent,
                "steps": self.steps,
                "reason": "white noise plus a Gaussian process over the joint angles per "
                          "socket, sizes at the maximum of the evidence"}


def socket_blocks(layout, keep) -> list:
    """Per socket: the indices of its kept contact rows (among the layout's contact rows)
    and their squared joint-angle distances [rad^2]."""
    campaign = layout.campaign
    group = campaign.group[layout.contact_rows]
    kept = keep[layout.contact_rows]
    q = np.radians(campaign.q[layout.contact_rows])
    blocks = []
    for g in np.unique(group):
        rows = np.flatnonzero((group == g) & kept)
        if len(rows):
            Q = q[rows]
            blocks.append((rows, np.sum((Q[:, None, :] - Q[None, :, :]) ** 2, axis=-1)))
    return blocks


class _Basis:
    """Each socket's centred kernel at one length scale, diagonalised: ``H K H = U diag(lam) U^T``
    (``K`` of unit amplitude). A covariance ``sigma^2 I + a^2 H K H`` is then diagonal in ``U``,
    so every ``(sigma, a)`` costs one weighted product, not a factorisation."""

    def __init__(self, blocks, ell):
        self.ell = ell
        self.U, lam = [], []
        for rows, d2 in blocks:
            K = np.exp(-0.5 * d2 / ell ** 2)
            K = K - K.mean(axis=0, keepdims=True) - K.mean(axis=1, keepdims=True) + K.mean()
            w, U = np.linalg.eigh(K)
            self.U.append(U)
            lam.append(np.clip(w, 0.0, None))
        self.lam = np.tile(np.concatenate(lam), 3)  # coordinate-major, as `project` stacks

    def project(self, blocks, Jc, e):
        """``U^T`` of each socket's rows, coordinate by coordinate, stacked."""
        Js, es = [], []
        for k in range(3):
            for (rows, _), U in zip(blocks, self.U):
                idx = 3 * rows + k
                Js.append(U.T @ Jc[idx])
                es.append(U.T @ e[idx])
        return np.vstack(Js), np.concatenate(es)


class _Linear:
    """The residuals of one linearisation: the contact rows in mm (projected on a basis),
    the others whitened as the solve whitens them."""

    def __init__(self, problem, x, data, sigma_contact):
        res, J = problem.evaluate(x, data)
        r = problem.layout.stack(res)
        c0, nc, other = problem.layout.contact_span()
        self.e = r[c0:c0 + nc] * sigma_contact
        self.Jc = J[c0:c0 + nc] * sigma_contact
        self.r_o, self.J_o = r[other], J[other]
        self.A_o, self.b_o = self.J_o.T @ self.J_o, self.J_o.T @ self.r_o
        self.q_o = float(self.r_o @ self.r_o)
        self.x = x
        self._proj = {}

    def projected(self, blocks, basis):
        if basis.ell not in self._proj:
            self._proj = {basis.ell: basis.project(blocks, self.Jc, self.e)}
        return self._proj[basis.ell]


#: A pivot of the normal equations' Cholesky factor this far below the largest is round-off
#: (a direction held by no row and no prior factors to ~1e-16 instead of failing, depending on
#: the LAPACK): the system is singular.
SINGULAR_RTOL = 1e-12


def _normal(lin, P, Jp, ep, w):
    """``(Jw, A, b)``: the projected contact Jacobian `Jp` weighted by `w` (the inverse
    covariance, diagonal in the basis) and the normal equations ``A dx = -b`` of the
    linearised generalised fit with the prior precision `P`."""
    Jw = Jp * w[:, None]
    return Jw, lin.A_o + Jw.T @ Jp + np.diag(P), lin.b_o + Jw.T @ ep + P * lin.x


def log_evidence(lin, P, blocks, basis, sigma, a):
    """``(step, log evidence)`` of the generalised fit linearised at ``lin.x``, with white
    noise `sigma` and process amplitude `a` [mm] at the length scale of `basis`.

    ``log p = -1/2 [min_dx (|r + J dx|^2_C + |x + dx|^2_P) + log det(J^T C^-1 J + P)
    + log det C] + 1/2 sum log P_ii`` (the flat nuisance parameters, socket centres
    and tool offsets, drop out of the comparison: every candidate has them).
    """
    Jp, ep = lin.projected(blocks, basis)
    w = 1.0 / (sigma * sigma + a * a * basis.lam)
    _, A, b = _normal(lin, P, Jp, ep, w)
    quad = lin.q_o + float(np.sum(w * ep * ep))
    try:
        L = np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        return np.zeros_like(lin.x), -np.inf
    pivots = np.diag(L) ** 2
    if pivots.min() <= SINGULAR_RTOL * pivots.max():  # a factor of round-off: not determined
        return np.zeros_like(lin.x), -np.inf
    y = solve_triangular(L, b, lower=True)
    Sb = solve_triangular(L.T, y, lower=False)
    objective = quad - float(y @ y) + float(lin.x @ (P * lin.x))
    logdet_a = 2.0 * float(np.sum(np.log(np.diag(L))))
    value = -0.5 * (objective + logdet_a - float(np.sum(np.log(w))))
    return -Sb, value + 0.5 * float(np.sum(np.log(P[P > 0])))


def _sizes(lin, P, blocks, basis, sigma, a):
    """``(sigma, a, log evidence)`` at the evidence's maximum for the length of `basis`,
    from `sigma`, `a` (`a` 0: the independent model, `a` held there): Fisher scoring of
    the variance components (restricted maximum likelihood, the step's uncertainty
    counted), each step halved until the evidence does not fall, to a relative change of
    1e-3."""
    Jp, ep = lin.projected(blocks, basis)
    D = np.stack([np.ones_like(basis.lam), basis.lam])  # each component's covariance, diagonal
    theta = np.array([sigma * sigma, a * a])
    free = 2 if a > 0 else 1
    floor = np.array([1e-6, 1e-6 if free == 2 else 0.0]) * theta.sum()

    def evidence_of(t):
        return log_evidence(lin, P, blocks, basis, float(np.sqrt(t[0])), float(np.sqrt(t[1])))[1]

    current = evidence_of(theta)
    for _ in range(MAX_SIZE_ITER):
        w = 1.0 / (D.T @ theta)
        Jw, A, b = _normal(lin, P, Jp, ep, w)
        try:
            S = np.linalg.inv(A)
        except np.linalg.LinAlgError:
            break
        u = w * (ep + Jp @ (-S @ b))       # W rho, rho the residual at the step's optimum
        JS = Jw @ S
        m = np.sum(JS * Jw, axis=1)         # diag of W J A^-1 J^T W
        score = 0.5 * (D @ (u * u) - D @ (w - m))
        # Fisher information 1/2 tr(P D_k P D_l), P = W - Jw A^-1 Jw^T, without forming P
        G = [Jw.T @ (Jw * d[:, None]) for d in D]
        fisher = np.empty((2, 2))
        for k in range(2):
            for q in range(2):
                dd = D[k] * D[q]
                fisher[k, q] = 0.5 * (np.sum(w * w * dd) - 2.0 * np.sum(w * m * dd)
                                      + np.sum((G[k] @ S) * (G[q] @ S).T))
        step = np.zeros(2)
        try:
            step[:free] = np.linalg.solve(fisher[:free, :free], score[:free])
        except np.linalg.LinAlgError:
            break
        for _ in range(30):
            trial = np.maximum(theta + step, floor)
            value = evidence_of(trial)
            if value >= current - 1e-9:
                break
            step *= 0.5
        else:
            break
        change = np.max(np.abs(trial - theta)[:free] / np.maximum(theta, floor)[:free])
        theta, current = trial, value
        if change < 1e-3:
            break
    return float(np.sqrt(theta[0])), float(np.sqrt(theta[1])), current


def _choose(lin, P, blocks):
    """``(sigma, a, basis)`` of the largest evidence, and the best independent model's
    evidence: the length scale by a coarse grid refined by a bounded 1-D search, at each
    length the two sizes at their own maximum (:func:`_sizes`)."""
    from scipy.optimize import minimize_scalar

    rows = np.concatenate([3 * r[:, None] + np.arange(3) for r, _ in blocks]).ravel()
    v = max(float(np.mean(lin.e[rows] ** 2)), 1e-12)
    cache, last = {}, [(np.sqrt(0.5 * v), np.sqrt(0.5 * v))]

    def best_at(log_ell):
        key = round(float(log_ell), 6)
        if key not in cache:
            basis = _Basis(blocks, float(np.exp(log_ell)))
            start = last[0] if last[0][1] > 0 else (np.sqrt(0.5 * v), np.sqrt(0.5 * v))
            sigma, a, ev = _sizes(lin, P, blocks, basis, *start)
            last[0] = (sigma, a)
            cache[key] = (ev, (sigma, a), basis)
        return cache[key]

    grid = np.log(START_LENGTHS)
    k = int(np.argmax([best_at(g)[0] for g in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    minimize_scalar(lambda g: -best_at(g)[0], bounds=(lo, hi), method="bounded",
                    options={"xatol": 0.05, "maxiter": 8})
    ev, (sigma, a), basis = max(cache.values(), key=lambda c: c[0])
    _, _, ev_indep = _sizes(lin, P, blocks, basis, np.sqrt(v), 0.0)
    return sigma, a, basis, ev_indep


def fit_correlated(problem, x, data, keep, sigma_contact, precision, bounds, std_scale):
    """Generalised least squares from the independent fit's `x`.

    Parameters
    ----------
    problem : Problem
    x : ndarray
        The converged independent solve (decision units).
    data : dict
        Its packed inputs (:meth:`Layout.pack`).
    keep : ndarray of bool
        The rows kept by the outlier rejection.
    sigma_contact : float
        The sigma the contact rows of `data` are whitened with [mm].
    precision : ndarray
        The prior precision (decision units) the solve used.
    bounds : (lbx, ubx)
    std_scale : ndarray
        A scale per decision variable below which a step counts as settled (the
        independent fit's std, decision units).

    Returns
    -------
    (x, ErrorModel, whiten) : the generalised estimate, the error model, and
    ``whiten(J, res)`` giving the Jacobian and the stacked residuals of the
    generalised fit (contact rows whitened by each socket's covariance), for
    its covariance and sigma factor. None when there is no contact row; a string saying why
    when the independent model stands (the evidence prefers it, or some direction of the
    decision vector is held by no row and no prior).
    """
    lay = problem.layout
    blocks = socket_blocks(lay, keep)
    if not blocks:
        return None
    lbx, ubx = bounds
    P = np.asarray(precision, float)
    lin = _Linear(problem, np.asarray(x, float), data, sigma_contact)
    sigma, amp, basis, ev_indep = _choose(lin, P, blocks)
    steps = 0
    for steps in range(1, MAX_STEPS + 1):
        dx, _ = log_evidence(lin, P, blocks, basis, sigma, amp)
        x_new = np.clip(lin.x + dx, lbx, ubx)
        settled = np.all(np.abs(x_new - lin.x) <= 1e-3 * std_scale)
        lin = _Linear(problem, x_new, data, sigma_contact)
        if settled:
            break
    _, ev = log_evidence(lin, P, blocks, basis, sigma, amp)
    if not (np.isfinite(ev) and np.isfinite(ev_indep)):
        return ("the generalised fit is not determined: some direction of the parameters is "
                "held by no row and no prior")
    if ev < ev_indep:
        return f"the evidence prefers independent errors (by {ev_indep - ev:.1f})"
    c0, nc, other = lay.contact_span()
    root_w = 1.0 / np.sqrt(sigma * sigma + amp * amp * basis.lam)

    def whiten(J, r):
        """The generalised fit's Jacobian and residuals (whitened; contact rows by socket)."""
        Jp, ep = basis.project(blocks, J[c0:c0 + nc] * sigma_contact, r[c0:c0 + nc] * sigma_contact)
        return np.vstack([J[other], Jp * root_w[:, None]]), np.concatenate([r[other], ep * root_w])

    model = ErrorModel(float(sigma), float(amp), float(basis.ell), float(ev), ev_indep, steps)
    return lin.x, model, whiten
