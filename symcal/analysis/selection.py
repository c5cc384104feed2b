"""Which parameters of an imported model contact data can identify.

A synthetic contact + spacing campaign of the model (numerical IK inside the
joint limits) gives the Jacobian whose base parameters, chosen as
``symcal analyze`` chooses them, are the parameters an imported model marks.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import InputError
from ..kinematics.model import RobotModel

__all__ = ["synthetic_contact_campaign", "select_identified", "select_terms"]


def synthetic_contact_campaign(model: RobotModel, n_positions: int = 4, rows: int = 30,
                               spacing: float = 50.0, seed: int = 0, sigma: float = 0.0,
                               return_sockets: bool = False):
    """A contact campaign of `model`: `n_positions` plates with two sockets `spacing` mm
    apart, `rows` configurations per socket (numerical IK inside the joint limits).

    With `sigma` [mm], every configuration puts the ball at the socket centre
    plus Gaussian seating noise of that sd per coordinate (the joint angles are
    exact, as a robot records them). With `return_sockets`, also returns the
    true socket centres ``{group: [x, y, z]}``.
    """
    from ..measurements.campaign import Campaign
    from ..kinematics.chain import Chain
    from ..kinematics.numik import NumericalIK

    rng = np.random.default_rng(seed)
    chain = Chain(model)
    nik = NumericalIK(chain)
    lim = model.limits
    kinds, groups, qs, lengths = [], [], [], []
    made, centres = 0, {}
    for _ in range(20 * n_positions):
        if made == n_positions:
            break
        q0 = rng.uniform(lim[:, 0] * 0.8, lim[:, 1] * 0.8, (1, model.n_joints))
        c0 = chain.tool_pose(q0)[0, :3, 3]
        u = rng.normal(size=3)
        u[2] = 0.0
        c1 = c0 + spacing * u / max(np.linalg.norm(u), 1e-9)
        sockets = []
        for c in (c0, c1):
            T = np.repeat(np.eye(4)[None], rows, 0)
            T[:, :3, 3] = c + (rng.normal(0, sigma, (rows, 3)) if sigma else 0.0)
            seeds = np.clip(q0 + rng.normal(0, 25.0, (rows, model.n_joints)), lim[:, 0], lim[:, 1])
            q, ok = nik.refine(seeds, T)
            if ok.sum() < rows // 2:
                break
            sockets.append(q[ok])
        if len(sockets) < 2:
            continue
        made += 1
        centres[f"P{made}/0"], centres[f"P{made}/1"] = c0.tolist(), c1.tolist()
        for h, q in enumerate(sockets):
            for qi in q:
                kinds.append("contact"), groups.append(f"P{made}/{h}"), qs.append(qi)
                lengths.append(np.nan)
        kinds.append("spacing"), groups.append(f"P{made}/0~P{made}/1")
        qs.append(np.full(model.n_joints, np.nan)), lengths.append(spacing)
    if made < 2:
        raise InputError("could not build a synthetic contact campaign for this model "
                         "(numerical IK found too few configurations)")
    n = len(kinds)
    xyz = np.where(np.array(kinds)[:, None] == "spacing", np.nan, 0.0) * np.ones((n, 3))
    c = Campaign(np.array(kinds), np.array(groups), np.array(qs), xyz, np.array(lengths),
                 np.arange(2, n + 2), "<synthetic contact campaign>").validate(model.n_joints)
    return (c, centres) if return_sockets else c


def select_identified(model: RobotModel, campaign=None) -> tuple:
    """The base parameters of `model`'s marked set for a contact + spacing campaign.

    The marked parameters are ranked and regrouped the way ``symcal analyze``
    chooses base parameters (pivoted QR of the whitened Jacobian with the
    socket centres eliminated); the redundant ones are unmarked.

    Returns
    -------
    model : RobotModel
        Identifying only the base parameters.
    base : dict
        :func:`symcal.analysis.base.base_parameters` output.
    """
    campaign = campaign if campaign is not None else synthetic_contact_campaign(model)
    b = _base_of(model, campaign)
    return _keep(model, b["base"]), b


def _base_of(model, campaign, compiled: bool = True) -> dict:
    """:func:`base_parameters` of `model`'s identified set on `campaign`, at nominal."""
    from .base import base_parameters
    from ..fit.identify import Identification, SolveOptions, initial_sphere_centres
    from ..fit.information import eliminate_nuisance

    ident = Identification(model, campaign, compiled=compiled)
    C0 = initial_sphere_centres(ident.chain, campaign)
    data = ident._data(campaign.xyz, np.ones(campaign.n_rows, bool), SolveOptions(), C0)
    _, J = ident.evaluate(np.zeros(ident.nx), data)
    J[:, :ident.nid] /= ident.x_to_file
    return base_parameters(eliminate_nuisance(J, ident.nid), list(ident.names))


def _keep(model: RobotModel, names) -> RobotModel:
    names = set(names)
    bounds = {k: v for k, v in model.bound_overrides.items() if k in names}
    prior = {k: v for k, v in model.prior.items() if k in names}
    return replace(model.with_identified(names), bound_overrides=bounds, prior=prior)


def select_terms(model: RobotModel, campaign) -> tuple:
    """`model` without the joint-error terms that `campaign` cannot tell apart.

    The same base-parameter analysis as :func:`select_identified`, on the
    campaign's own rows at nominal; a term is dropped when it is redundant
    (``cos q`` of a joint that hardly moves is its zero offset; every term of
    a joint whose axis passes through a ball tool does nothing). The
    geometric parameters are left as they are.

    Returns
    -------
    model : RobotModel
        With only the separable terms (dropped terms leave the chain too).
    dropped : dict
        ``{term: {base_name: coefficient}}``: what each dropped term is
        confused with (empty: it has no effect at all).
    """
    from ..kinematics.model import is_term

    if not model.terms:
        return model, {}
    b = _base_of(model, campaign, compiled=False)
    dropped = {k: v for k, v in b["redundant"].items() if is_term(k)}
    if not dropped:
        return model, {}
    kept = {k: v for k, v in model.terms.items() if k not in dropped}
    m = _keep(model, [n for n in model.identified if n not in dropped])
    return replace(m, terms=kept), dropped


