"""Groups, not only rows: a socket, a sphere or a plate position wrong as a whole.

The robust rounds (:mod:`.robust`) judge each row against the scale of its own group, so a
group whose every row is off together (a plate that moved while it was measured, a socket
mislabelled, another tool) passes them. Here each group is judged against the other
groups, by two scores:

- **scatter**: the residual variance of group ``g`` [mm^2 per coordinate],
  ``v_g = sum |r_i|^2 / (k n_g - 3)`` (``k`` = 3 coordinates for contact rows, 2 for point
  rows; 3 for the centre);
- **shift**: the largest mean shift between the rows before and after a split in recording
  order (:func:`shift_statistic`), taken relative to a linear function of the joint angles,
  so that model error, which follows the configuration, is not read as a move.

Each is compared on a log scale with the median of all groups, in units of the larger of
the groups' robust spread (Rousseeuw and Croux's Qn: sockets are seated more or less
repeatably, and the arm's own model error differs between them) and the sampling sd of the
group's own score under independent rows (``sqrt(2 / dof)`` for the variance,
:func:`_null_sd_log_shift` for the shift). Judging against the other groups makes an error
every group shares (the model's own drift) harmless. The plate positions (sockets joined by
spacing rows) are judged the same way on their rows together, against the other positions;
a position is named when it is an outlier, or when every one of its sockets is. A group
wrong as a whole pulls the fit toward itself and so hides; the leading suspect is therefore
scored again at a fit without its position (:func:`unit_scores`).

:data:`Z_GROUP` and :data:`Z_SHIFT` are calibrated in simulation by
``studies/group_outliers.py``, on campaigns that carry model error the geometric fit cannot
absorb (gear errors from an independent engine, at the real robots' residual level) and the
order a hand-guided arm records its rows in: a false alarm in at most 1% of clean campaigns
(docs/howto/trust.md gives the figures, and the detection rates).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Z_GROUP", "Z_SHIFT", "MIN_GROUPS", "group_scatter", "outlying_groups",
           "shift_statistic", "unit_scores", "without_groups"]

#: A group whose log residual variance is this many robust sds above the groups' median is
#: wrong as a whole (studies/group_outliers.py: the smallest of the thresholds tried with at
#: most 0.5% false alarms over 600 clean campaigns with model error, seed 0).
Z_GROUP = 6.0
#: A group or position whose log mean-shift statistic in recording order is this many robust
#: sds above the units' median moved while it was measured (chosen with Z_GROUP).
Z_SHIFT = 5.0
#: Fewer groups than this of one kind: no spread to judge a group against; nothing is tested.
MIN_GROUPS = 4
#: A unit whose score is within this of its threshold is scored again at a fit without it.
REFIT_MARGIN = 3.0
#: Whether the shift test first takes out a linear function of the joint angles.
SHIFT_COVARIATES = True
#: The shortest segment of a split in recording order [rows].
MIN_SEGMENT = 5


def group_scatter(model, result, campaign) -> dict:
    """``{group: (kind, sum of squared residuals [mm^2], coordinates, rows, e, q)}`` of the rows
    the solve kept, at the result's parameters and centres (contact: the ball centre against
    the socket centre; point: the sphere centre's lateral offset in the camera frame; a group
    the solve left out: at its least-squares centre at those parameters); `e`,
    shape (rows, 3 or 2) [mm], the residuals in recording (file) order, and `q`, shape (rows,
    joints) [rad], the rows' joint angles."""
    from ..kinematics.chain import Chain

    cal = model.with_deviations(result.deviations())
    rejected = set(int(v) for v in result.residuals.get("rejected_lines", []) or [])
    out = {}
    for kind, dim in (("contact", 3), ("point", 2)):
        for g in dict.fromkeys(campaign.group[campaign.kind == kind]):
            rows = np.flatnonzero((campaign.kind == kind) & (campaign.group == g)
                                  & ~np.isin(campaign.line, list(rejected)))
            if len(rows) < 2:
                continue
            T = Chain(cal).tool_pose(campaign.q[rows], cal.nominal_vector())
            c = (np.asarray(result.spheres[g], float) if g in result.spheres
                 else _centre(kind, T, campaign.xyz[rows]))  # a group the solve left out
            if kind == "point":
                p = np.einsum("nji,nj->ni", T[:, :3, :3], c - T[:, :3, 3])
                e = p[:, :2] - campaign.xyz[rows, :2]
            else:  # the contact point: the tool point plus the row's offset in the tool frame
                e = T[:, :3, 3] + np.einsum("nij,nj->ni", T[:, :3, :3],
                                            campaign.xyz[rows]) - c
            out[str(g)] = (kind, float(np.sum(e ** 2)), dim * len(rows), len(rows), e,
                           np.radians(campaign.q[rows]))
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
    `groups`), the unit nearest to a threshold (within :data:`REFIT_MARGIN`) is therefore
    scored again against the other groups' residuals at the fit without it (without its
    whole plate position, when it is a socket of one), its own residuals as first fitted:
    a clean unit scores about the same, and a unit that pulled the fit stands out from
    groups it no longer spoils. The units left out take those scores.

    Returns
    -------
    dict
        ``scatter``: :func:`group_scatter`; ``units``: a list of ``{name, groups, kind,
        position, z_scatter, z_shift}``, a group's or position's log residual variance and
        log mean-shift statistic (:func:`shift_statistic`), each against the other units of
        its kind (:func:`_robust_z`); ``refits``: ``{tuple(groups): Result}`` of the fits
        made. Fewer than :data:`MIN_GROUPS` units of a kind: no scores (``-inf``).
    """
    scatter, units = _all_scores(model, result, campaign)
    refits = {}
    scored = [u for u in units if np.isfinite(u["z_scatter"])]
    top = max(scored, key=lambda u: _excess(u, z_crit, z_shift), default=None)
    if refit is not None and top is not None and _excess(top, z_crit, z_shift) > -REFIT_MARGIN:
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


def shift_statistic(e, q=None, min_segment: int = MIN_SEGMENT) -> float:
    """The largest mean shift between the rows before and after a split in recording order.

    For a split after row ``k`` (both segments at least `min_segment` rows), the squared
    size of the step ``1[i >= k]`` in the residuals, ``|s'^T e'|^2 / |s'|^2``, over the
    variance per coordinate left after it, ``s^2``: a chi-square with `dim` dof at each split
    for independent rows; the maximum over the splits is returned. With `q`, the step and
    the residuals (``s'``, ``e'``) are first made orthogonal to a linear function of the
    joint angles: model error the geometric fit cannot absorb is a smooth function of the
    configuration, nearly linear over one socket's configurations, and it drifts in
    recording order when the configurations do; a plate that moved is a step in time.

    Parameters
    ----------
    e : array_like, shape (n, dim), [mm]
        A group's residuals in recording order.
    q : array_like, shape (n, joints), [rad], optional
        The rows' joint angles.
    """
    e = np.asarray(e, float)
    n, dim = e.shape
    k = np.arange(min_segment, n - min_segment + 1)
    X = np.ones((n, 1))
    if q is not None:
        X = np.hstack([X, np.asarray(q, float) - np.mean(q, 0)])
    U, sv, _ = np.linalg.svd(X, full_matrices=False)
    U = U[:, sv > 1e-9 * sv[0]]
    if len(k) == 0 or n - U.shape[1] - 1 < 2:
        return 0.0
    S = (np.arange(n)[:, None] >= k[None, :]).astype(float)  # the steps, one a column
    S -= U @ (U.T @ S)
    E = e - U @ (U.T @ e)
    ss = np.maximum(np.sum(S ** 2, 0), 1e-12)
    between = np.sum((S.T @ E) ** 2, 1) / ss
    within = (np.sum(E ** 2) - between) / (dim * (n - U.shape[1] - 1))
    return float(np.max(between / np.maximum(within, 1e-300)))


def _null_sd_log_shift(rows: float, groups: int) -> float:
    """The sd of ``log`` of a sum of `groups` :func:`shift_statistic` of independent
    Gaussian rows, `rows` a group: ``rows^-0.22 / sqrt(groups)``, a fit to the sds measured
    in 2,000 draws each (0.52, 0.47, 0.43, 0.41 at 20, 30, 45, 60 rows of 3 coordinates; of
    two groups of 20 and 30 rows, 0.39 and 0.34), within 0.02 (tests/test_groups.py checks
    30 rows)."""
    return float(rows) ** -0.22 / np.sqrt(groups)


def _scores(units: dict, scatter: dict, position: bool) -> list:
    """Both scores of each unit (``{name: [groups]}``) against the others (see
    :func:`unit_scores`)."""
    if not units:
        return []
    names = list(units)
    dof = np.array([max(1, sum(scatter[g][2] - 3 for g in units[u])) for u in names], float)
    v = np.array([sum(scatter[g][1] for g in units[u]) for u in names]) / dof
    t = np.array([sum(shift_statistic(scatter[g][4], scatter[g][5] if SHIFT_COVARIATES else None)
                      for g in units[u]) for u in names])
    rows = np.array([np.mean([scatter[g][3] for g in units[u]]) for u in names])
    floor_t = [_null_sd_log_shift(r, len(units[u])) for r, u in zip(rows, names)]
    z_v = _robust_z(v, np.sqrt(2.0 / dof))
    z_t = _robust_z(t, np.array(floor_t))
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
