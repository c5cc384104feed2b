"""Prior scales and the contact sigma chosen by the data: empirical Bayes (the evidence).

An imported arm carries a Gaussian prior on its deviations, one scale for the
lengths (``a``, ``d``, mm) and one for the angles (``theta``, ``alpha``,
``beta``, deg). How wide should it be? A constant chosen on the arms at hand
is a guess about every other arm. Here the width is what the fit's own data
make most probable: the scales that maximise the marginal likelihood (the
*evidence*) of the whitened residuals ``r(x)``,

    log p(y | s, sigma) = -1/2 |r(x*)|^2 - 1/2 x*^T P x* - 1/2 log det(J^T J + P)
                          + 1/2 log det P_prior - sum_k N_k log sigma_k + const,

with ``J`` the Jacobian at the MAP estimate ``x*`` (Gauss-Newton, the
linearisation the solve already uses), ``P`` the prior precision (zero for
the flat nuisance parameters: sphere or socket centres, tool offsets) and
``sigma_k`` the sigma of each kind of row that is estimated (the contact rows).

Its stationary point is MacKay's fixed point (Bishop, *Pattern Recognition
and Machine Learning*, Sec. 3.5.2), one update per group ``g``:

    s_g^2 = sum_{i in g} u_i^2 / gamma_g,   gamma_g = sum_{i in g} (1 - P_ii S_ii),
    sigma_c^2 = sum_c e_c^2 / (N_c - gamma_c),

``u_i`` the deviation in file units, ``S = (J^T J + P)^-1`` the posterior
covariance, ``gamma_g`` the number of the group's parameters that the data
determine, ``e_c`` the contact residuals in mm and ``N_c - gamma_c`` their
redundancy (the sum of ``1 - h_ii`` over the hat matrix's diagonal, the
variance-component estimate). The update is iterated to its fixed point on the
Gauss-Newton model of the last MAP solve (:func:`linear_fixed_point`, no
nonlinear solve), then a new MAP solve (warm-started) linearises again, until a
MAP solve's own update changes no scale by more than :data:`RTOL`.

Nothing here was tuned on a robot: the only numbers are a convergence
tolerance, an iteration cap and a guard against a zero scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.model import is_term

__all__ = ["RTOL", "MAX_ITER", "PriorGroups", "prior_groups", "EvidenceStep", "evidence_step",
           "variance_component", "linear_fixed_point", "MAX_INNER"]

#: The fixed point has converged when no scale changes by more than this, relatively.
RTOL = 1e-3
#: MAP solves at most in the evidence loop.
MAX_ITER = 30
#: Updates at most on one linearisation (:func:`linear_fixed_point`); each costs a
#: linear solve of the decision vector's size, no MAP solve.
MAX_INNER = 200
#: A scale never falls below this fraction of its start (a guard: the evidence
#: of a group the data cannot see at all has its optimum at zero width).
MIN_FRACTION = 1e-3


@dataclass(frozen=True)
class PriorGroups:
    """The decision variables that share one prior scale.

    Attributes
    ----------
    names : tuple of str
        ``"length"`` [mm], ``"angle"`` [deg], ``"harmonic"`` [deg],
        ``"compliance"`` [deg/(N m)].
    index : tuple of ndarray
        Decision-vector indices of each group.
    start : tuple of float
        The model's own scale of each group (the mean of its prior sds), the
        loop's start and the reference of :data:`MIN_FRACTION`.
    """

    names: tuple
    index: tuple
    start: tuple
    #: decision-vector indices and sds [mm, deg] of the measured priors (held, not rescaled)
    fixed: tuple = ((), ())

    def precision(self, scales, x_to_file, nx: int) -> np.ndarray:
        """Prior precision of every decision variable for group `scales` [mm, deg]."""
        p = np.zeros(nx)
        for idx, s in zip(self.index, scales):
            p[idx] = (x_to_file[idx] / s) ** 2
        idx, sd = (np.asarray(v, int if k == 0 else float) for k, v in enumerate(self.fixed))
        p[idx] = (x_to_file[idx] / sd) ** 2
        return p


def group_of(model, name: str) -> str:
    """``"length"``, ``"angle"`` (MDH angles), ``"harmonic"`` or ``"compliance"`` (the
    joint-error terms)."""
    if is_term(name):
        return "compliance" if name.startswith("c") else "harmonic"
    return "angle" if model.is_angle(name) else "length"


def prior_groups(model, names) -> PriorGroups | None:
    """Length, angle and joint-error groups of the parameters with a prior (None: no prior).

    The joint-error terms have a scale of their own per kind: how large they
    are says nothing about the manufacturing tolerances of the links, and the
    evidence of a kind the data do not support drives its scale (and its
    terms) to zero. (One scale per joint or per harmonic order, tried on the
    shared robots, moved the mean held-out change of the harmonics by under one
    percentage point.)
    """
    names = list(names)
    measured = set(model.prior_measured)  # a measurement's sd, not a tolerance: held
    out_names, out_idx, out_start = [], [], []
    for group in ("length", "angle", "harmonic", "compliance"):
        idx = np.array([k for k, n in enumerate(names) if n in model.prior
                        and n not in measured and group_of(model, n) == group], int)
        if len(idx):
            out_names.append(group)
            out_idx.append(idx)
            out_start.append(float(np.mean([model.prior[names[k]] for k in idx])))
    if not out_names:
        return None  # only measured priors (or none): the declared prior as it is
    held = [k for k, n in enumerate(names) if n in model.prior and n in measured]
    return PriorGroups(tuple(out_names), tuple(out_idx), tuple(out_start),
                       (tuple(held), tuple(float(model.prior[names[k]]) for k in held)))


@dataclass(frozen=True)
class EvidenceStep:
    """One fixed-point update.

    Attributes
    ----------
    scales : tuple of float
        New prior scale of each group [mm or deg].
    gamma : tuple of float
        Parameters of each group the data determine (``gamma_g``).
    sigma_contact : float or None
        New contact sigma [mm] (None when it is not estimated).
    log_evidence : float
        At the current scales and sigma (up to a constant).
    """

    scales: tuple
    gamma: tuple
    sigma_contact: float | None
    log_evidence: float


def evidence_step(J, x, rss, precision, groups: PriorGroups, x_to_file, scales,
                  contact=None) -> EvidenceStep:
    """MacKay's update of the prior scales (and the contact sigma) at a MAP estimate.

    Parameters
    ----------
    J : ndarray, shape (m, nx)
        Jacobian of the whitened residuals in decision units, rejected rows zero.
    x : ndarray, shape (nx,)
        The MAP estimate in decision units (deviations first).
    rss : float
        Sum of the squared whitened residuals at `x`.
    precision : ndarray, shape (nx,)
        The prior precision `x` was solved with.
    groups : PriorGroups
    x_to_file : ndarray, shape (n_identified,)
        Decision units to file units (mm, deg).
    scales : sequence of float
        The scales `precision` came from [mm or deg].
    contact : tuple, optional
        ``(rows, residuals_mm, sigma)``: the indices of the kept contact
        residuals among the rows of `J`, their residuals [mm] and the sigma
        they were whitened with. Estimates the contact sigma too.
    """
    gram_c = None
    if contact is not None:
        rows, e_mm, sigma = contact
        Jc = J[rows]
        gram_c = (Jc.T @ Jc, float(np.sum(np.asarray(e_mm) ** 2)), len(rows), sigma)
    return _step(J.T @ J, x, rss, precision, groups, x_to_file, scales, gram_c)


def _inverse(H):
    """``(S, log det H)`` of a symmetric ``H`` from one eigendecomposition: ``S`` its
    pseudo-inverse (eigenvalues below 1e-12 of the largest dropped), the log-determinant
    ``inf`` unless ``H`` is positive definite."""
    w, V = np.linalg.eigh(H)
    keep = w > 1e-12 * max(float(w[-1]), 0.0)
    S = (V[:, keep] / w[keep]) @ V[:, keep].T
    logdet = float(np.sum(np.log(w))) if w[0] > 0 else np.inf
    return S, logdet


def _step(G, x, rss, precision, groups, x_to_file, scales, gram_c, inverse=None) -> EvidenceStep:
    """:func:`evidence_step` from the Gram matrix ``G = J^T J`` (and ``gram_c``, the
    contact rows' ``(Jc^T Jc, sum e_mm^2, n, sigma)``; ``inverse``: :func:`_inverse` of
    ``G + diag(precision)`` when the caller has it)."""
    S, logdet = inverse if inverse is not None else _inverse(G + np.diag(precision))
    new, gamma = [], []
    for idx, s, s0 in zip(groups.index, scales, groups.start):
        u = x[idx] * x_to_file[idx]
        g = float(np.sum(1.0 - precision[idx] * np.diag(S)[idx]))
        gamma.append(g)
        new.append(max(float(np.sqrt(np.sum(u ** 2) / g)) if g > 1e-9 else s, MIN_FRACTION * s0))
    sigma_new = None
    log_ev = -0.5 * rss - 0.5 * float(x @ (precision * x))
    log_ev += -0.5 * logdet
    log_ev += 0.5 * float(np.sum(np.log(precision[precision > 0])))
    if gram_c is not None:
        Gc, e2, n, sigma = gram_c
        sigma_new = _component(e2, n - float(np.sum(S * Gc)))  # n - tr(S Gc) = sum of 1 - h_ii
        log_ev -= n * np.log(sigma)
    return EvidenceStep(tuple(new), tuple(gamma), sigma_new, float(log_ev))


def linear_fixed_point(J, r, x, groups: PriorGroups, x_to_file, scales, contact=None):
    """MacKay's fixed point on the Gauss-Newton model of the residuals at `x`.

    Between two MAP solves of :func:`symcal.fit.prior.evidence_loop`, the
    residuals are taken as linear in the decision vector, ``r + J dx``: the MAP
    estimate of every trial scale is then one linear solve, and the fixed point
    of that model costs no nonlinear solve at all. The loop's next MAP solve
    starts from the scales this returns, and it stops when a MAP solve's own
    update no longer moves them (so the answer is the fixed point of the full
    model, as before; only the number of MAP solves changes).

    Parameters
    ----------
    J, r : ndarray
        Jacobian and whitened residuals at `x` (rows as :meth:`Problem.evaluate`).
    x : ndarray
        The MAP estimate the model is taken at.
    groups, x_to_file : as :func:`evidence_step`
    scales : sequence of float
        Where the iteration starts.
    contact : tuple, optional
        ``(rows, sigma)``: the kept contact residuals' rows and the sigma `r` was
        whitened with; the contact sigma is estimated with the scales.

    Returns
    -------
    ``(scales, sigma_contact)`` (``sigma_contact`` None without `contact`).
    """
    A, b, rr = J.T @ J, J.T @ r, float(r @ r)
    s, sigma = list(scales), None
    if contact is not None:
        rows, sigma0 = contact
        Jc, rc = J[rows], r[rows]
        Ac, bc, rrc = Jc.T @ Jc, Jc.T @ rc, float(rc @ rc)
        A, b, rr = A - Ac, b - bc, rr - rrc  # the other rows keep their weights
        sigma = sigma0
    for _ in range(MAX_INNER):
        P = groups.precision(s, x_to_file, len(x))
        G, g, gram_c = A, b, None
        if sigma is not None:  # the contact rows reweighted from sigma0 to sigma
            w2 = (sigma0 / sigma) ** 2
            G, g = A + w2 * Ac, b + w2 * bc
        inverse = _inverse(G + np.diag(P))
        dx = -inverse[0] @ (g + P * x)
        rss = rr + 2.0 * dx @ b + dx @ A @ dx
        if sigma is not None:
            e2 = sigma0 ** 2 * (rrc + 2.0 * dx @ bc + dx @ Ac @ dx)  # contact residuals, mm^2
            rss += e2 / sigma ** 2
            gram_c = (w2 * Ac, e2, len(rows), sigma)
        step = _step(G, x + dx, rss, P, groups, x_to_file, s, gram_c, inverse)
        old, s = [*s, sigma], list(step.scales)
        if sigma is not None and step.sigma_contact:
            sigma = step.sigma_contact
        if max(abs(u / v - 1.0) for u, v in zip([*s, sigma], old) if v) < RTOL / 10:
            break
    return s, sigma


def variance_component(Jk, S, e_mm) -> float | None:
    """The sigma [mm] that residuals `e_mm` of one kind show: ``sqrt(sum e^2 / redundancy)``.

    The redundancy is the sum of ``1 - h_ii`` over their rows `Jk` of the
    whitened Jacobian, ``h_ii`` the hat-matrix diagonal with ``S = (J^T J +
    P)^-1`` (the prior precision ``P`` counted): the share of the residual
    degrees of freedom those rows hold. None when it is 1 or less.
    """
    h = np.sum((Jk @ S) * Jk, axis=1)
    return _component(float(np.sum(np.asarray(e_mm) ** 2)), float(np.sum(1.0 - h)))


def _component(e2: float, redundancy: float) -> float | None:
    """``sqrt(e2 / redundancy)``, None when the redundancy is 1 or less."""
    return float(np.sqrt(e2 / redundancy)) if redundancy > 1.0 else None
