"""Groups, not only rows: a socket, a sphere or a plate position wrong as a whole.

The robust rounds (:mod:`.robust`) judge each row against the scale of its own group, so a
group whose every row is off together (a plate that moved while it was measured, a socket
mislabelled, another tool) passes them. Here each group, and each plate position (sockets
joined by spacing rows, their rows together), is judged by two scores:

- **scatter**: the residual variance of group ``g`` [mm^2 per coordinate],
  ``v_g = sum |r_i|^2 / (k n_g - 3)`` (``k`` = 3 coordinates for contact rows, 2 for point
  rows; 3 for the centre), on a log scale against the median of the other units, in units
  of the larger of their robust spread (Rousseeuw and Croux's Qn: sockets are seated more
  or less repeatably, and the arm's own model error differs between them) and the sampling
  sd of the group's own score (``sqrt(2 / dof)``). Judging against the other groups makes
  an error every group shares harmless. A group wrong as a whole pulls the fit toward
  itself and so hides; the leading suspect is therefore scored again at a fit without its
  position (:func:`unit_scores`).
- **shift**: the largest mean shift between the rows before and after a split in recording
  order (:func:`shift_statistic`): a plate that moved is a step in time. The model error
  that follows the joints' angles drifts while a hand guides the arm, and would read as a
  shift; what is left after the joint-error terms drifts too, less. So the score is the
  normal quantile of the statistic's tail probability under rows that are AR(1) in
  recording order, at the lag-1 correlation the arm's groups share (:func:`_shift_scores`):
  an absolute score, which a step in one group does not dilute by raising a spread it is
  judged against. A plate position's shift is one step common to its sockets
  (:func:`common_shift_statistic`): a plate is rigid, so its sockets move by the same
  vector, and a common step has 3 dof where the sum of the sockets' own has 3 per socket.

In a contact campaign, both are read at a fit with the joint-error terms :data:`JUDGE_TERMS`
when the model has none (:meth:`symcal.fit.identify.Identification.group_judge`,
:func:`judged_with_terms`): the model error that follows the joints' angles differs from
socket to socket and drifts in recording order; taken out, it no longer hides a group that
is wrong, nor looks like one. A position is named when it
is an outlier, or when every one of its sockets is.

:data:`Z_GROUP` and :data:`Z_SHIFT` are calibrated in simulation by
``studies/group_outliers.py``, on campaigns that carry model error from an independent
engine at the real robots' residual level (gear errors that follow each joint's own angle,
and errors that follow the other joints', which no joint-error term models) and the order
a hand-guided arm records its rows in: a false alarm in at most 1% of clean campaigns
(docs/howto/trust.md gives the figures, and the detection rates).
"""

from __future__ import annotations

import numpy as np

from .group_shift import (MIN_SEGMENT, NULL_DRAWS, _common_shift_max, _normal_score,  # noqa: F401
                          _null_common_shift, _null_shift, _shift_max, _shift_scores,
                          common_shift_statistic, lag1_correlation, shift_statistic)

__all__ = ["Z_GROUP", "Z_SHIFT", "MIN_GROUPS", "JUDGE_TERMS", "common_shift_statistic",
           "group_scatter", "judged_with_terms", "lag1_correlation", "outlying_groups", "shift_statistic",
           "unit_scores", "without_groups"]

#: A group whose log residual variance is this many robust sds above the groups' median is
#: wrong as a whole; and (:data:`Z_SHIFT`) a group or position whose mean-shift statistic in
#: recording order has a normal score above this moved while it was measured. The pair is
#: the smallest on a grid (5, 6, 7 x 3.5, 4, 4.5, 5, 5.5) with at most 0.5% false alarms over
#: 600 clean campaigns of studies/group_outliers.py (seed 0: 0.05 and 0.1 mm seating noise,
#: model error at the real robots' level), so that another seed's 1% has a margin; chosen
#: when a position's shift was the sum of its sockets', and kept for the common step
#: (fresh seeds: at most 1% false alarms; docs/howto/trust.md).
Z_GROUP = 6.0
#: See :data:`Z_GROUP`.
Z_SHIFT = 5.0
#: Fewer groups than this of one kind: no spread to judge a group against; nothing is tested.
MIN_GROUPS = 4
#: A unit whose score is within this of its threshold is scored again at a fit without it.
REFIT_MARGIN = 3.0
#: The joint-error terms (harmonic order, compliance) of the fit the groups are judged at
#: when the model has none (:meth:`symcal.fit.identify.Identification.group_judge`; the
#: evidence scales them to what the data support): the model error that follows the
#: joints' angles is taken out before a group is judged.
JUDGE_TERMS = (2, True)


def group_scatter(model, result, campaign) -> dict:
    """``{group: (kind, sum of squared residuals [mm^2], coordinates, rows, e)}`` of the rows
    the solve kept, at the result's parameters and centres (contact: the ball centre against
    the socket centre; point: the sphere centre's lateral offset in the camera frame; a group
    the solve left out: at its least-squares centre at those parameters); `e`,
    shape (rows, 3 or 2) [mm], the residuals in recording (file) order."""
    from ..kinematics.chain import Chain

    cal = model.with_deviations(result.deviations())
    chain, x = Chain(cal), cal.nominal_vector()  # one chain for every group
    rejected = set(int(v) for v in result.residuals.get("rejected_lines", []) or [])
    out = {}
    for kind, dim in (("contact", 3), ("point", 2)):
        for g in dict.fromkeys(campaign.group[campaign.kind == kind]):
            rows = np.flatnonzero((campaign.kind == kind) & (campaign.group == g)
                                  & ~np.isin(campaign.line, list(rejected)))
            if len(rows) < 2:
                continue
            T = chain.tool_pose(campaign.q[rows], x)
            c = (np.asarray(result.spheres[g], float) if g in result.spheres
                 else _centre(kind, T, campaign.xyz[rows]))  # a group the solve left out
            if kind == "point":
                p = np.einsum("nji,nj->ni", T[:, :3, :3], c - T[:, :3, 3])
                e = p[:, :2] - campaign.xyz[rows, :2]
            else:  # the contact point: the tool point plus the row's offset in the tool frame
                e = T[:, :3, 3] + np.einsum("nij,nj->ni", T[:, :3, :3],
                                            campaign.xyz[rows]) - c
            out[str(g)] = (kind, float(np.sum(e ** 2)), dim * len(rows), len(rows), e)
    return out


def _centre(kind, T, xyz) -> np.ndarray:
    """The least-squares centre [mm] of a group's rows at tool poses `T`: contact, the mean
    contact point; point, the sphere centre whose lateral offsets best match `xyz`."""
    if kind == "contact":
        return np.mean(T[:, :3, 3] + np.einsum("nij,nj->ni", T[:, :3, :3], xyz), 0)
    M = np.transpose(T[:, :3, :3], (0, 2, 1))[:, :2, :]  # lateral rows of R^T
    y = xyz[:, :2] + np.einsum("nij,nj->ni", M, T[:, :3, 3])
    return np.linalg.lstsq(M.reshape(-1, 3), y.reshape(-1), rcond=None)[0]


def _positions(campaign) -> dict:
    """``{position: [sockets]}``: contact groups joined by spacing rows (connected)."""
    parent = {}

    def find(a):
        while parent.setdefault(a, a) != a:
            a = parent[a]
        return a

    for g in campaign.group[campaign.kind == "spacing"]:
        a, _, b = str(g).partition("~")
        parent[find(a)] = find(b)
    comps = {}
    for g in list(parent):
        comps.setdefault(find(g), []).append(g)
    out = {}
    for members in comps.values():
        members = sorted(members)
        heads = {m.rsplit("/", 1)[0] for m in members}
        out[heads.pop() if len(heads) == 1 else "+".join(members)] = members
    return out


def outlying_groups(model, result, campaign, z_crit: float = Z_GROUP,
                    z_shift: float = Z_SHIFT, refit=None) -> list:
    """The groups (and plate positions) wrong as a whole, worst first.

    Returns
    -------
    list of dict
        ``{name, groups, kind, rms_mm, z, rows, test}``: `groups` the campaign groups to
        leave out (a position: all its sockets), `rms_mm` their residual RMS per row (3-D for
        contact rows, lateral for point rows), `z` the largest score, `test` which test gave
        it (``scatter``: the residual variance; ``shift``: a mean shift in recording order).
        With `refit` (see :func:`unit_scores`), the leading suspect is judged at a fit
        without it.
    """
    scores = unit_scores(model, result, campaign, refit, z_crit, z_shift)
    scatter, units = scores["scatter"], scores["units"]

    def over(u):
        return u["z_scatter"] > z_crit or u["z_shift"] > z_shift

    flagged = {u["name"]: u for u in units if not u["position"] and over(u)}
    out = []
    for u in (u for u in units if u["position"]):
        if over(u) or all(m in flagged for m in u["groups"]):
            worst = max([u] + [flagged[m] for m in u["groups"] if m in flagged],
                        key=lambda v: _excess(v, z_crit, z_shift))
            out.append(_entry(u["name"], u["groups"], scatter, worst, z_crit, z_shift))
            for m in u["groups"]:
                flagged.pop(m, None)
    out += [_entry(g, [g], scatter, u, z_crit, z_shift) for g, u in flagged.items()]
    return sorted(out, key=lambda e: -e["z"])


def unit_scores(model, result, campaign, refit=None, z_crit: float = Z_GROUP,
                z_shift: float = Z_SHIFT) -> dict:
    """Both scores of every group and plate position (the units the rule judges).

    A group wrong as a whole pulls the fit, which spreads its error over the other groups
    and hides it. With `refit` (``refit(groups) -> Result or None``: the same solve without
    `groups`), the unit whose scatter is nearest to its threshold (within
    :data:`REFIT_MARGIN`) is therefore scored again against the other groups' residuals at
    the fit without it (without its whole plate position, when it is a socket of one), its
    own residuals as first fitted: a clean unit scores about the same, and a unit that
    pulled the fit stands out from groups it no longer spoils. The units left out take
    those scores. (A step in recording order is not spread by the fit: the shift is read
    within each group.)

    Returns
    -------
    dict
        ``scatter``: :func:`group_scatter`; ``units``: a list of ``{name, groups, kind,
        position, z_scatter, z_shift}``: a group's or position's log residual variance
        against the other units of its kind (:func:`_robust_z`), and the normal score of its
        mean-shift statistic under its null (:func:`_shift_scores`); ``refits``:
        ``{tuple(groups): Result}`` of the fits made. Fewer than :data:`MIN_GROUPS` units of
        a kind: no scores (``-inf``).
    """
    scatter, units = _all_scores(model, result, campaign)
    refits = {}
    scored = [u for u in units if np.isfinite(u["z_scatter"])]
    top = max(scored, key=lambda u: u["z_scatter"], default=None)
    if refit is not None and top is not None and top["z_scatter"] > z_crit - REFIT_MARGIN:
        key = next((tuple(u["groups"]) for u in units if u["position"]
                    and set(top["groups"]) <= set(u["groups"])), tuple(top["groups"]))
        again = refits[key] = refit(list(key))
        if again is not None:  # the others where it did not pull them; it as it was fitted
            merged = {**group_scatter(model, again, campaign), **{g: scatter[g] for g in key}}
            fresh = {u["name"]: u for u in _all_scores(model, None, campaign, merged)[1]}
            units = [fresh.get(u["name"], u) if set(u["groups"]) <= set(key) else u
                     for u in units]
    return {"scatter": scatter, "units": units, "refits": refits}


def _all_scores(model, result, campaign, scatter=None):
    scatter = group_scatter(model, result, campaign) if scatter is None else scatter
    units = []
    for kind in ("contact", "point"):
        names = [g for g, v in scatter.items() if v[0] == kind]
        units += _scores({g: [g] for g in names}, scatter, False)
    positions = {p: m for p, m in _positions(campaign).items()
                 if len(m) > 1 and all(g in scatter for g in m)}
    units += _scores(positions, scatter, True)  # a position judged on its rows together
    return scatter, units


def judged_with_terms(campaign) -> bool:
    """Whether the groups are judged at a fit with joint-error terms: a campaign of contact
    rows (and their spacings) only, with :data:`MIN_GROUPS` sockets or more. Sockets are
    visited by a hand guiding the arm, so the model error drifts in recording order; this is
    the case the rule was calibrated on (studies/group_outliers.py). Spheres seen by a
    camera from planned poses are judged at the solve's own fit."""
    kinds = set(np.unique(campaign.kind))
    return kinds <= {"contact", "spacing"} and \
        len(set(campaign.group[campaign.kind == "contact"])) >= MIN_GROUPS


def _scores(units: dict, scatter: dict, position: bool) -> list:
    """Both scores of each unit (``{name: [groups]}``; see :func:`unit_scores`): the scatter
    against the other units, the shift (:func:`_shift_scores`) against its null."""
    if not units:
        return []
    names = list(units)
    dof = np.array([max(1, sum(scatter[g][2] - 3 for g in units[u])) for u in names], float)
    v = np.array([sum(scatter[g][1] for g in units[u]) for u in names]) / dof
    z_v = _robust_z(v, np.sqrt(2.0 / dof))
    z_t = _shift_scores(units, scatter)
    if len(units) < MIN_GROUPS:
        z_v = z_t = np.full(len(names), -np.inf)
    return [{"name": u, "groups": list(units[u]), "kind": scatter[units[u][0]][0],
             "position": position, "z_scatter": float(a), "z_shift": float(b)}
            for u, a, b in zip(names, z_v, z_t)]


def _robust_z(x, floor) -> np.ndarray:
    """``(log x - median) / max(Qn, floor)`` over the units: Qn (:func:`qn_scale`), not 1.4826
    MAD, because with a dozen units MAD is so noisy that the largest of 12 standard normal
    z's exceeds 4 in 3.8% of draws (Qn: 1.2%; 20,000 draws)."""
    lx = np.log(np.maximum(np.asarray(x, float), 1e-300))
    return (lx - np.median(lx)) / np.maximum(qn_scale(lx), floor)


#: Qn's small-sample factors below 10 values (Croux and Rousseeuw 1992).
_QN_SMALL = {2: 0.399, 3: 0.994, 4: 0.512, 5: 0.844, 6: 0.611, 7: 0.857, 8: 0.669, 9: 0.872}


def qn_scale(x) -> float:
    """Rousseeuw and Croux's Qn scale of `x`: the ``h(h-1)/2``-th smallest of the pairwise
    distances (``h = n // 2 + 1``), times 2.2219 and the small-sample factor ``n / (n + 1.4)``
    (odd `n`) or ``n / (n + 3.8)`` (even `n`; tabulated below 10), so that it is the sd at
    Gaussian data. 0 for fewer than 2 values."""
    x = np.asarray(x, float)
    n = len(x)
    if n < 2:
        return 0.0
    d = np.sort(np.abs(x[:, None] - x[None, :])[np.triu_indices(n, 1)])
    h = n // 2 + 1
    c = _QN_SMALL.get(n, n / (n + 1.4) if n % 2 else n / (n + 3.8))
    return float(2.2219 * c * d[h * (h - 1) // 2 - 1])


def _excess(u, z_crit, z_shift) -> float:
    return max(u["z_scatter"] - z_crit, u["z_shift"] - z_shift)


def _entry(name, groups, scatter, u, z_crit, z_shift) -> dict:
    ss = sum(scatter[g][1] for g in groups)
    rows = sum(scatter[g][3] for g in groups)
    test = "scatter" if u["z_scatter"] - z_crit >= u["z_shift"] - z_shift else "shift"
    return {"name": name, "groups": list(groups), "kind": scatter[groups[0]][0],
            "rms_mm": float(np.sqrt(ss / rows)), "z": u["z_" + test], "rows": rows,
            "test": test}


def without_groups(campaign, groups):
    """`campaign` without the rows of `groups` and the spacing rows that name one of them."""
    drop = set(groups)
    keep = [i for i, (k, g) in enumerate(zip(campaign.kind, campaign.group))
            if not (str(g) in drop or (k == "spacing" and drop & set(str(g).split("~"))))]
    return campaign.subset(keep)
