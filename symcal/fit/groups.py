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
  vector, and a common step has 3 dof where the sum of the sockets' own has 3 a socket.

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

import functools

import numpy as np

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
#: Draws of the shift statistic's null (:func:`_null_shift`), for each group size.
NULL_DRAWS = 4000
#: The joint-error terms (harmonic order, compliance) of the fit the groups are judged at
#: when the model has none (:meth:`symcal.fit.identify.Identification.group_judge`; the
#: evidence scales them to what the data support): the model error that follows the
#: joints' angles is taken out before a group is judged.
JUDGE_TERMS = (2, True)
#: The shortest segment of a split in recording order [rows].
MIN_SEGMENT = 5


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


def shift_statistic(e, min_segment: int = MIN_SEGMENT) -> float:
    """The largest mean shift between the rows before and after a split in recording order.

    For a split before row ``k`` (both segments at least `min_segment` rows), the squared
    size of the step ``1[i >= k]`` in the residuals about their mean, ``|s'^T e'|^2 /
    |s'|^2``, over the variance per coordinate left after it: a chi-square with `dim` dof
    at each split for independent rows; the maximum over the splits is returned.

    Parameters
    ----------
    e : array_like, shape (n, dim), [mm]
        A group's residuals in recording order.
    """
    return float(_shift_max(np.asarray(e, float)[None], min_segment)[0])


def common_shift_statistic(es, min_segment: int = MIN_SEGMENT) -> float:
    """:func:`shift_statistic` of a plate position: one step, the same vector in every socket.

    A plate is rigid: when it slips, its sockets move together, by one vector ``d``. Each
    socket ``g`` gets its own split ``k_g`` (its rows are recorded at other times), and the
    step ``d`` is common: its least-squares size ``|sum_g c_g|^2 / sum_g w_g`` (``c_g`` the
    contrast of socket g's centred rows at its split, ``w_g = k_g (n_g - k_g) / n_g``), over
    the variance per coordinate left after it. The splits are chosen by coordinate ascent from
    each socket's own best split (exact for one socket, where this is
    :func:`shift_statistic`). Against the sum of the sockets' own statistics, a common step
    has `dim` dof instead of ``dim`` per socket, so a slip stands out from fewer chances.

    Parameters
    ----------
    es : sequence of array_like, each shape (n_g, dim), [mm]
        The residuals of the position's sockets, each in recording order.
    """
    t = _common_shift_max([np.asarray(e, float)[None] for e in es], min_segment)
    return float(t[0]) if len(t) else 0.0


def _contrasts(E, min_segment):
    """Of (draws, n, dim) residual sets: the contrast of each split (draws, splits, dim),
    its weight ``k (n - k) / n`` (splits,) and the centred sum of squares (draws,)."""
    m, n, dim = E.shape
    k = np.arange(min_segment, n - min_segment + 1)
    E = E - E.mean(1, keepdims=True)
    after = np.cumsum(E[:, ::-1], 1)[:, ::-1]  # after[:, i] = sum of rows i..n-1
    return after[:, k], k * (n - k) / n, np.sum(E ** 2, (1, 2))


def _shift_max(E, min_segment: int = MIN_SEGMENT) -> np.ndarray:
    """:func:`shift_statistic` of each of `E`'s (draws, n, dim) residual sets, by cumulative
    sums (the step's contrast with the centred rows is the sum of the rows after it)."""
    m, n, dim = E.shape
    if n - 2 * min_segment + 1 <= 0 or n < 4:
        return np.zeros(m)
    C, w, ss = _contrasts(E, min_segment)
    between = np.sum(C ** 2, 2) / w
    within = (ss[:, None] - between) / (dim * (n - 2))
    return np.max(between / np.maximum(within, 1e-300), 1)


#: Sweeps of :func:`_common_shift_max`'s coordinate ascent over the sockets' splits.
COMMON_SWEEPS = 4


def _common_shift_max(Es, min_segment: int = MIN_SEGMENT) -> np.ndarray:
    """:func:`common_shift_statistic` of each draw of the sockets' residual sets `Es` (a list
    of (draws, n_g, dim) arrays)."""
    Es = [E for E in Es if E.shape[1] - 2 * min_segment + 1 > 0 and E.shape[1] >= 4]
    if not Es:
        return np.zeros(0)
    if len(Es) == 1:
        return _shift_max(Es[0], min_segment)
    parts = [_contrasts(E, min_segment) for E in Es]
    m, dim = Es[0].shape[0], Es[0].shape[2]
    rows = np.arange(m)
    split = [np.argmax(np.sum(C ** 2, 2) / w, 1) for C, w, _ in parts]  # each socket's own

    def totals(skip):
        c = sum(p[0][rows, split[h]] for h, p in enumerate(parts) if h != skip)
        return c, sum(p[1][split[h]] for h, p in enumerate(parts) if h != skip)

    for _ in range(COMMON_SWEEPS):
        for g, (C, w, _) in enumerate(parts):
            c, v = totals(g)
            split[g] = np.argmax(np.sum((c[:, None] + C) ** 2, 2) / (v[:, None] + w), 1)
    c, v = totals(None)
    between = np.sum(c ** 2, 1) / v
    n = sum(E.shape[1] for E in Es)
    within = (sum(p[2] for p in parts) - between) / (dim * (n - len(Es) - 1))
    return between / np.maximum(within, 1e-300)


def lag1_correlation(e) -> float:
    """The lag-1 autocorrelation of a group's residuals in recording order (about their mean,
    pooled over the coordinates)."""
    e = np.asarray(e, float)
    e = e - e.mean(0)
    den = float(np.sum(e * e))
    return float(np.sum(e[1:] * e[:-1]) / den) if den > 0 and len(e) > 2 else 0.0


def _null_shift(n: int, dim: int, rho: float, draws: int = NULL_DRAWS) -> np.ndarray:
    """Sorted :func:`shift_statistic` of `draws` residual sets of `n` rows whose coordinates
    are stationary AR(1) in recording order with lag-1 correlation `rho` (fewer draws for
    large groups: at most ``2e7`` numbers)."""
    return _null_common((int(n),), int(dim), int(round(100 * rho)), int(draws))


def _null_common_shift(sizes, dim: int, rho: float, draws: int = NULL_DRAWS) -> np.ndarray:
    """Sorted :func:`common_shift_statistic` of `draws` positions whose sockets have `sizes`
    rows, each socket's coordinates stationary AR(1) in recording order with lag-1
    correlation `rho`, independent of the others'."""
    return _null_common(tuple(int(n) for n in sizes), int(dim), int(round(100 * rho)),
                        int(draws))


@functools.lru_cache(maxsize=512)
def _null_common(sizes, dim, rho_pct, draws):
    from scipy.signal import lfilter

    rho = rho_pct / 100.0
    m = int(max(50, min(draws, 2e7 // max(sum(sizes) * dim, 1))))
    # the same null every run (one socket: the seed of the earlier single-group null)
    rng = np.random.default_rng([sizes[0], dim, rho_pct, draws] if len(sizes) == 1
                                else [*sizes, dim, rho_pct, draws])
    s = np.sqrt(1.0 - rho ** 2)
    Es = []
    for n in sizes:
        w = rng.standard_normal((m, n, dim))
        w[:, 0] /= s  # a stationary start
        Es.append(lfilter([s], [1.0, -rho], w, axis=1))
    return np.sort(_common_shift_max(Es))


def _normal_score(t: float, null: np.ndarray) -> float:
    """The standard-normal quantile of `t`'s upper-tail probability under the sorted `null`
    draws; beyond the top tenth of them, an exponential tail fitted to it (a maximum of
    chi-squares has one), so that scores are finite and ordered far out."""
    from scipy.stats import norm

    m = len(null)
    q = null[int(0.9 * m)]
    if t > q:
        top = null[null > q]
        p = 0.1 * np.exp(-(t - q) / max(float(np.mean(top - q)) if len(top) else 1.0, 1e-12))
    else:
        p = (m - np.searchsorted(null, t, side="right") + 1) / (m + 1)
    return float(norm.isf(max(p, 1e-300)))


def _shift_scores(units: dict, shift: dict) -> np.ndarray:
    """Each unit's shift score: the normal score of its shift statistic (a group's own; a
    position's, one step common to its sockets: :func:`common_shift_statistic`) under
    independent AR(1) rows at the units' pooled lag-1 correlation (the median over the
    groups, clipped to [0, 0.9]: the part of the model error that drifts in recording order,
    shared by the arm's groups, is not a move)."""
    rho = float(np.clip(np.median([lag1_correlation(shift[g][4]) for u in units.values()
                                   for g in u]), 0.0, 0.9))
    out = []
    for name, groups in units.items():
        es = [shift[g][4] for g in groups]
        t = common_shift_statistic(es)
        null = _null_common_shift([len(e) for e in es], es[0].shape[1], rho)
        out.append(_normal_score(t, null) if len(null) else -np.inf)
    return np.array(out)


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
