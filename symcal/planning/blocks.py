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
    """

    A: np.ndarray
    B: np.ndarray
    group: np.ndarray
    a: np.ndarray
    n_groups: int
    names: list
    x_to_file: np.ndarray
    Q: np.ndarray | None = None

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
                      self.n_groups, self.names, self.x_to_file, self.Q)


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
