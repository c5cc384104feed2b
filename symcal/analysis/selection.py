"""Which parameters of an imported model contact data can identify: on the real arm.

A synthetic contact + spacing campaign of the model (numerical IK inside the
joint limits) gives the Jacobian whose base parameters, chosen as
``symcal analyze`` chooses them, are the parameters an imported model marks.

The drawing is not the arm. At the nominal's exact geometry (axes exactly
perpendicular and intersecting, a ball exactly on the last axis) a parameter
can be redundant that is not on any real arm, whose deviations break the
coincidence: the xArm7's ``d6`` and ``alpha6`` with the ball on axis 7. So the
base set is chosen at the nominal and then completed at
:data:`N_GENERIC` random geometries near it, deviations of the prior's size
(:func:`generic_perturbations`): every candidate that raises the rank there
too is kept, as **weak** (the data see it only through the arm's deviations,
so the prior holds it where they do not). What is redundant at every
geometry (``theta1``, ``d1`` with free sockets) stays out.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import InputError
from ..kinematics.model import RobotModel

__all__ = ["synthetic_contact_campaign", "select_identified", "select_terms", "N_GENERIC",
           "generic_perturbations"]

#: Random geometries near the nominal at which the base set is completed: a
#: parameter is kept as weak only if it raises the rank at every one of them.
N_GENERIC = 3
#: At a geometry near the nominal, a parameter that raises the rank by a singular value
#: above this fraction of the largest (unit columns) is not redundant there. An exact
#: redundancy (``theta1`` with free sockets) stays at round-off, 1e-12 and below; a
#: parameter freed by deviations of the prior's size rises to their square at least,
#: about 1e-5 (the xArm7's ``d6``: 1e-4 to 7e-4). So this threshold, unlike the rank's
#: :data:`~symcal.fit.information.RANK_RTOL` (what a fit's rank counts, and so what
#: is identified), separates what is redundant on every arm from what is faint.
STRUCTURAL_RTOL = 1e-8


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


def select_identified(model: RobotModel, campaign=None, n_generic: int = N_GENERIC,
                      seed: int = 0) -> tuple:
    """The parameters of `model`'s marked set that a contact + spacing campaign identifies
    on the real arm.

    The marked parameters are ranked and regrouped at the nominal the way
    ``symcal analyze`` chooses base parameters (pivoted QR of the whitened
    Jacobian with the socket centres eliminated). The set is then completed
    at `n_generic` random geometries near the nominal
    (:func:`generic_perturbations`): a parameter redundant at the nominal that
    raises the rank at every one of them, by more than a fit's rank tolerance,
    is kept too, as weak. One that raises it only faintly (above round-off,
    below that tolerance) is real on the arm but no campaign like this one
    determines it: it is left out and reported as faint. The rest are
    unmarked.

    Returns
    -------
    model : RobotModel
        Identifying the base parameters and the weak ones.
    base : dict
        :func:`symcal.analysis.base.base_parameters` output at the nominal, with
        ``weak``: ``{name: {base_name: coefficient}}``, the weak parameters and
        what they are confused with at the nominal's exact geometry, ``faint``
        (the same, left out), and ``redundant`` without either (what no
        geometry near the nominal separates).
    """
    campaign = campaign if campaign is not None else synthetic_contact_campaign(model)
    ident, data = _jacobian_setup(model, campaign)
    b = _base_of(model, campaign, setup=(ident, data))
    weak, faint = (_generic_additions(model, b["base"], n_generic, seed, campaign)
                   if n_generic else ([], []))
    b = {**b, "weak": {n: b["redundant"][n] for n in weak},
         "faint": {n: b["redundant"][n] for n in faint},
         "redundant": {k: v for k, v in b["redundant"].items() if k not in weak + faint}}
    return _keep(model, [n for n in ident.names if n in set(b["base"]) | set(weak)]), b


def generic_perturbations(model: RobotModel, n: int, seed: int = 0) -> np.ndarray:
    """`n` random deviation vectors of `model`'s identified set, of the prior's size.

    Each parameter's deviation is Gaussian with its prior sd (the mean prior sd
    of its kind, lengths or angles, for the tool offsets that have none; the
    imported arm's defaults when the model has no prior at all).

    Returns
    -------
    ndarray, shape (n, n_identified), [mm or deg]
    """
    from ..robots.urdf import PRIOR_ANGLE_DEG, PRIOR_LENGTH_MM

    names = list(model.identified)
    by_kind = {}
    for want in (True, False):
        sds = [v for k, v in model.prior.items() if model.is_angle(k) == want]
        by_kind[want] = float(np.mean(sds)) if sds else (PRIOR_ANGLE_DEG if want else
                                                         PRIOR_LENGTH_MM)
    sd = np.array([model.prior.get(k, by_kind[model.is_angle(k)]) for k in names])
    return np.random.default_rng(seed).normal(size=(n, len(names))) * sd


def _jacobian_setup(model, campaign, compiled: bool = True):
    from ..fit.identify import Identification, SolveOptions, initial_sphere_centres

    ident = Identification(model, campaign, compiled=compiled)
    C0 = initial_sphere_centres(ident.chain, campaign)
    return ident, ident._data(campaign.xyz, np.ones(campaign.n_rows, bool), SolveOptions(), C0)


def _reduced_jacobian(ident, data) -> np.ndarray:
    """The robot Jacobian [per mm, per deg] at the nominal, the socket centres eliminated."""
    from ..fit.information import eliminate_nuisance

    _, J = ident.evaluate(np.zeros(ident.nx), data)
    J[:, :ident.nid] /= ident.x_to_file
    return eliminate_nuisance(J, ident.nid)


def _base_of(model, campaign, compiled: bool = True, setup=None) -> dict:
    """:func:`base_parameters` of `model`'s identified set on `campaign`, at nominal."""
    from .base import base_parameters

    ident, data = setup if setup is not None else _jacobian_setup(model, campaign, compiled)
    return base_parameters(_reduced_jacobian(ident, data), list(ident.names))


def _generic_additions(model, base, n_generic, seed, campaign) -> tuple:
    """``(weak, faint)``: the parameters outside `base` that raise the rank at every one of
    `n_generic` geometries near the nominal (added greedily in
    :func:`base._preference_order`), `weak` by more than the rank tolerance of a fit
    (:data:`~symcal.fit.information.RANK_RTOL`, so a campaign like this one determines
    them), `faint` only by more than :data:`STRUCTURAL_RTOL` (real, but too faint to
    identify from data like these).

    Each geometry gets the campaign's configurations moved onto it (its rows
    consistent with it: a Jacobian taken off the rows' own geometry would see
    residuals, not parameters)."""
    from .base import _preference_order
    from ..fit.information import RANK_RTOL, scale_columns

    names = list(model.identified)
    order = [names[j] for j in _preference_order(names) if names[j] not in base]
    kept = {RANK_RTOL: None, STRUCTURAL_RTOL: None}
    for k, dev in enumerate(generic_perturbations(model, n_generic, seed)):
        true = model.with_deviations(dict(zip(names, dev)))
        c = _moved_campaign(model, true, campaign)
        Js, _ = scale_columns(_reduced_jacobian(*_jacobian_setup(true, c, compiled=False)), "norm")
        R = np.linalg.qr(Js, mode="r")  # the columns' geometry in a square factor
        for rtol, prev in kept.items():
            cols, added = [names.index(n) for n in base], []
            rank = _rank(R, cols, rtol)
            for n in order:
                r = _rank(R, cols + [names.index(n)], rtol)
                if r > rank:
                    cols, rank = cols + [names.index(n)], r
                    added.append(n)
            kept[rtol] = added if prev is None else [n for n in prev if n in added]
    weak = kept[RANK_RTOL] or []
    return weak, [n for n in kept[STRUCTURAL_RTOL] or [] if n not in weak]


def _moved_campaign(model, true, campaign):
    """`campaign`'s contact rows moved onto the geometry `true`: each configuration refined
    by the numerical IK (from where it was) until `true` puts the ball where `model` did,
    so that every socket's rows meet at one point again; rows that do not converge leave
    (and a socket whose every row left takes its spacing rows with it)."""
    from ..fit.groups import without_groups
    from ..kinematics.chain import Chain
    from ..kinematics.numik import NumericalIK

    rows = np.flatnonzero(campaign.kind == "contact")
    T = Chain(model).tool_pose(campaign.q[rows])
    q, ok = NumericalIK(Chain(true)).refine(campaign.q[rows], T)
    qs = np.array(campaign.q, float)
    qs[rows] = q
    keep = np.ones(campaign.n_rows, bool)
    keep[rows[~ok]] = False
    gone = set(campaign.group[rows]) - set(campaign.group[rows[ok]])
    moved = replace(campaign, q=qs).subset(np.flatnonzero(keep))
    return without_groups(moved, sorted(gone)) if gone else moved


def _rank(R, cols, rtol: float = STRUCTURAL_RTOL) -> int:
    """Rank of the columns `cols` of the matrix whose QR factor is `R` (the same singular
    values): those above `rtol` of the largest."""
    s = np.linalg.svd(R[:, cols], compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0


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


