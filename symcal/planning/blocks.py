"""Per-candidate information blocks and task matrices (see :mod:`.design`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CRITERIA = ("ds", "a", "task", "e")


@dataclass
class Blocks:
    """Whitened Jacobian blocks of the candidates, in decision units (mm, mrad).

    Attributes
    ----------
    A : ndarray (n, 2, p)
    B : ndarray (n, 2, 3)
    group : ndarray (n,) int
    a : ndarray (m, p)
    n_groups : int
    names : list of str
        The identified parameters.
    x_to_file : ndarray (p,)
        Multiply a decision-unit std by this for mm / deg.
    Q : ndarray (p, p) or None
        Task matrix: mean of J_t^T J_t over task poses (tool position).
    coupling : ndarray (3 G, 3 G) or None
        Information on the stacked nuisance centres from rows that carry no
        robot parameter and are always kept (the socket spacings of a contact
        campaign): it couples the groups, so the centres are eliminated
        jointly instead of one group at a time.
    prior : ndarray (p, p) or None
        Prior precision of the parameters (decision units), added to every
        design's information: the Bayesian criterion of a MAP fit.
    """

    A: np.ndarray
    B: np.ndarray
    group: np.ndarray
    a: np.ndarray
    n_groups: int
    names: list
    x_to_file: np.ndarray
    Q: np.ndarray | None = None
    coupling: np.ndarray | None = None
    prior: np.ndarray | None = None

    @property
    def p(self) -> int:
        return self.A.shape[2] if self.A.size else self.a.shape[1]

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.a.shape[0]

    def take(self, points, pairs) -> "Blocks":
        return Blocks(self.A[points], self.B[points], self.group[points], self.a[pairs],
                      self.n_groups, self.names, self.x_to_file, self.Q, self.coupling,
                      self.prior)


def blocks_from_campaign(model, campaign, centres: dict, sigma_point: float | None = None,
                         sigma_distance: float | None = None) -> tuple[Blocks, list]:
    """Blocks of every point row and distance pair of `campaign`, from the solve's row functions.

    The same compiled per-row residual Jacobians the solve maps over its rows
    (:mod:`symcal.fit.rowfuns`), evaluated at the model's parameters (zero
    deviation) and the given centres, whitened by the default or given sigmas.

    Parameters
    ----------
    centres : dict
        ``{group: (3,)}`` sphere centres [mm] the Jacobian is taken at.

    Returns
    -------
    blocks : Blocks
        Point blocks in campaign row order, pair rows in the order of
        ``campaign.distance_pairs``.
    groups : list of str
        The sphere name of each group index (first appearance).
    """
    from ..kinematics.chain import Chain
    from ..fit.options import SolveOptions
    from ..fit.rowfuns import decision_units, row_functions

    opts = SolveOptions(**{k: v for k, v in (("sigma_point", sigma_point),
                                             ("sigma_distance", sigma_distance)) if v is not None})
    names = list(model.identified)
    nid = len(names)
    x_to_internal, x_to_file = decision_units(model)
    chain = Chain(model)
    rows = row_functions(chain, x_to_internal)
    pr = campaign.point_rows
    groups = [str(g) for g in dict.fromkeys(campaign.group[pr])]
    missing = [g for g in groups if g not in centres]
    if missing:
        raise ValueError(f"no centre for sphere {', '.join(missing)}")
    gidx = {g: k for k, g in enumerate(groups)}
    group = np.array([gidx[g] for g in campaign.group[pr]], int)
    d0 = np.zeros(nid)
    m = len(pr)
    A, B = np.zeros((m, 2, nid)), np.zeros((m, 2, 3))
    if m:
        C = np.array([centres[g] for g in campaign.group[pr]], float).T
        _, J = rows.point["rj"].map(m)(np.radians(campaign.q[pr]).T, campaign.xyz[pr].T, d0, C,
                 np.full((1, m), 1.0 / opts.sigma_point))
        J = np.asarray(J).reshape(2, m, nid + 3).transpose(1, 0, 2)
        A, B = J[:, :, :nid], J[:, :, nid:]
    pairs = campaign.distance_pairs
    a = np.zeros((len(pairs), nid))
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        k = len(pairs)
        _, J = rows.distance["rj"].map(k)(np.radians(campaign.q[i]).T, campaign.xyz[i].T, np.radians(campaign.q[j]).T,
                 campaign.xyz[j].T, campaign.length[i][None, :], d0,
                 np.full((1, k), 1.0 / opts.sigma_distance_value))
        a = np.asarray(J).reshape(k, nid)
    return Blocks(A, B, group, a, len(groups), names, x_to_file), groups


def _tool_jacobian(model, q, ident_names):
    """Tool positions (k, 3) and d(position)/d(decision variable) (k, 3, p) at q [deg]."""
    from ..kinematics.chain import Chain
    from ..fit.rowfuns import decision_units

    chain = Chain(model)
    sub = model.with_identified(ident_names)  # columns in parameter-vector order
    idx = [model.index(n) for n in sub.identified]
    scale, _ = decision_units(sub)
    return chain.tool_pose(q)[:, :3, 3], chain.tool_position_jacobian(q)[:, :, idx] * scale


def task_matrix(model, q_task, ident_names) -> np.ndarray:
    """Mean ``J_t^T J_t`` of the tool position over task poses, decision units [mm^2 / unit^2]."""
    _, Jd = _tool_jacobian(model, q_task, ident_names)
    return np.einsum("tkp,tkq->pq", Jd, Jd) / len(Jd)


def gauge_task_matrix(model, qa, qb, ident_names) -> np.ndarray:
    """Mean ``g g^T`` over gauge moves, ``g = u^T (J_a - J_b)`` with u the move direction.

    ``trace(Q S^-1)`` is then the mean predicted variance of the executed
    gauge length [mm^2]: the ``task`` criterion for the paper's verification.
    """
    P, J = _tool_jacobian(model, np.concatenate([qa, qb]), ident_names)
    n = len(qa)
    Pa, Pb, Ja, Jb = P[:n], P[n:], J[:n], J[n:]
    u = (Pa - Pb) / np.linalg.norm(Pa - Pb, axis=1, keepdims=True)
    g = np.einsum("tk,tkp->tp", u, Ja - Jb)
    return g.T @ g / len(g)


def contact_blocks_from_campaign(model, campaign, sigma_contact: float | None = None,
                                 sigma_spacing: float | None = None,
                                 prior: bool = True) -> tuple[Blocks, list]:
    """Blocks of every contact row of `campaign`, its socket spacings as the coupling.

    A contact row gives three whitened residual rows ``[A_i  -I / sigma]``
    (robot parameters, socket centre), from the solve's compiled row
    functions at the model's parameters. A spacing ``|c_a - c_b| = L`` is a
    row on the centres alone, ``u^T (c_a - c_b) / sigma_spacing`` with ``u``
    the direction between the sockets' mean contact points on the model: it
    is always kept (it costs no measurement), so it enters as the coupling of
    the centres. With `prior`, the model's declared prior sds give the prior
    precision (the Bayesian criterion of the solve's MAP fit).

    Returns
    -------
    blocks : Blocks
        Contact blocks in campaign row order (``m = 0`` pairs).
    groups : list of str
        The socket of each group index (first appearance).
    """
    from ..kinematics.chain import Chain
    from ..fit.options import SolveOptions
    from ..fit.rowfuns import decision_units, row_functions

    opts = SolveOptions()
    sc = opts.sigma_contact if sigma_contact is None else float(sigma_contact)
    ss = opts.sigma_spacing if sigma_spacing is None else float(sigma_spacing)
    names = list(model.identified)
    nid = len(names)
    x_to_internal, x_to_file = decision_units(model)
    chain = Chain(model)
    rows_ = np.flatnonzero(campaign.kind == "contact")
    groups = [str(g) for g in dict.fromkeys(campaign.group[rows_])]
    gidx = {g: k for k, g in enumerate(groups)}
    group = np.array([gidx[g] for g in campaign.group[rows_]], int)
    m = len(rows_)
    A = np.zeros((m, 3, nid))
    if m:
        # the virtual machine: one evaluation does not repay a compilation
        rows = row_functions(chain, x_to_internal, compiled=False, kinds=("contact",))
        qr = np.radians(campaign.q[rows_]).T
        _, J = rows.contact["rj"].map(m)(qr, campaign.xyz[rows_].T, np.zeros(nid),
                                         np.zeros((3, m)), np.full((1, m), 1.0 / sc))
        A = np.asarray(J).reshape(3, m, nid + 3).transpose(1, 0, 2)[:, :, :nid]
    B = np.broadcast_to(-np.eye(3) / sc, (m, 3, 3)).copy()
    G = len(groups)
    coupling = None
    spacings = [(a, b) for _, a, b, _ in campaign.spacing_pairs() if a in gidx and b in gidx]
    if spacings:
        T = chain.tool_pose(campaign.q[rows_])
        x = np.einsum("nij,nj->ni", T[:, :3, :3], campaign.xyz[rows_]) + T[:, :3, 3]
        means = np.array([x[group == g].mean(axis=0) for g in range(G)])
        D = np.zeros((len(spacings), 3 * G))
        for s, (a, b) in enumerate(spacings):
            ia, ib = gidx[a], gidx[b]
            u = means[ia] - means[ib]
            u = u / max(np.linalg.norm(u), 1e-12)
            D[s, 3 * ia:3 * ia + 3] = u / ss
            D[s, 3 * ib:3 * ib + 3] = -u / ss
        coupling = D.T @ D
    P0 = prior_precision(model, names, x_to_file) if prior else None
    return (Blocks(A, B, group, np.zeros((0, nid)), G, names, x_to_file, coupling=coupling,
                   prior=P0), groups)


def prior_precision(model, names, x_to_file):
    """The model's declared prior as a precision in decision units (None without a prior);
    a parameter it declares no sd for is flat, as in the solve."""
    if not model.prior:
        return None
    sd = np.array([float(model.prior.get(n, np.inf)) for n in names]) / x_to_file
    return np.diag(np.where(np.isfinite(sd), 1.0 / sd ** 2, 0.0))
