"""Groups, not only rows: a socket, a sphere or a plate position wrong as a whole.

The robust rounds (:mod:`.robust`) judge each row against the scale of its own group, so a
group whose every row is off together (a plate that moved while it was measured, a socket
mislabelled, another tool) passes them. Here each group's scatter is judged against the
other groups': the residual variance of group ``g`` [mm^2 per coordinate],

    ``v_g = sum |r_i|^2 / (k n_g - 3)``

(``k`` = 3 coordinates for contact rows, 2 for point rows; 3 for the centre), compared on a
log scale with the median of all groups, in units of the larger of the groups' robust spread
(1.4826 MAD of ``log v``: sockets are seated more or less repeatably) and the sampling sd of
``log v_g`` (``sqrt(2 / dof_g)``). A group above :data:`Z_GROUP` is an outlier. The plate
positions (sockets joined by spacing rows) are judged the same way on their rows together,
against the other positions; a position is named when it is an outlier, or when every one
of its sockets is.

:data:`Z_GROUP` is calibrated in simulation by ``studies/group_outliers.py``: a plate moved
by 0.3 mm halfway through its rows found in at least 95% of draws, and a false alarm in at
most 1% of clean campaigns (docs/howto/trust.md gives the figures).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Z_GROUP", "MIN_GROUPS", "group_scatter", "outlying_groups", "without_groups"]

#: A group whose log residual variance is this many robust sds above the groups' median is
#: wrong as a whole (studies/group_outliers.py).
Z_GROUP = 4.0
#: Fewer groups than this of one kind: no spread to judge a group against; nothing is tested.
MIN_GROUPS = 4


def group_scatter(model, result, campaign) -> dict:
    """``{group: (kind, sum of squared residuals [mm^2], coordinates, rows)}`` of the rows the
    solve kept, at the result's parameters and centres (contact: the ball centre against the
    socket centre; point: the sphere centre's lateral offset in the camera frame)."""
    from ..kinematics.chain import Chain

    cal = model.with_deviations(result.deviations())
    rejected = set(int(v) for v in result.residuals.get("rejected_lines", []) or [])
    out = {}
    for kind, dim in (("contact", 3), ("point", 2)):
        for g in dict.fromkeys(campaign.group[campaign.kind == kind]):
            rows = np.flatnonzero((campaign.kind == kind) & (campaign.group == g)
                                  & ~np.isin(campaign.line, list(rejected)))
            if g not in result.spheres or len(rows) < 2:
                continue
            T = Chain(cal).tool_pose(campaign.q[rows], cal.nominal_vector())
            c = np.asarray(result.spheres[g], float)
            if kind == "point":
                p = np.einsum("nji,nj->ni", T[:, :3, :3], c - T[:, :3, 3])
                e = p[:, :2] - campaign.xyz[rows, :2]
            else:  # the contact point: the tool point plus the row's offset in the tool frame
                e = T[:, :3, 3] + np.einsum("nij,nj->ni", T[:, :3, :3],
                                            campaign.xyz[rows]) - c
            out[str(g)] = (kind, float(np.sum(e ** 2)), dim * len(rows), len(rows))
    return out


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


def outlying_groups(model, result, campaign, z_crit: float = Z_GROUP) -> list:
    """The groups (and plate positions) wrong as a whole, worst first.

    Returns
    -------
    list of dict
        ``{name, groups, kind, rms_mm, z}``: `groups` the campaign groups to leave out (a
        position: all its sockets), `rms_mm` their residual RMS per row (3-D for contact
        rows, lateral for point rows), `z` the largest score.
    """
    scatter = group_scatter(model, result, campaign)
    flagged = {}
    for kind in ("contact", "point"):
        names = [g for g, v in scatter.items() if v[0] == kind]
        flagged.update(_scores({g: [g] for g in names}, scatter, z_crit))
    positions = {p: m for p, m in _positions(campaign).items()
                 if len(m) > 1 and all(g in scatter for g in m)}
    whole = _scores(positions, scatter, z_crit)  # a position judged on its rows together
    out = []
    for pos, members in positions.items():
        if pos in whole or all(m in flagged for m in members):
            z = {**flagged, pos: whole.get(pos, -np.inf)}
            out.append(_entry(pos, members, scatter, {m: max(z[pos], z.get(m, -np.inf))
                                                      for m in members}))
            for m in members:
                flagged.pop(m, None)
    out += [_entry(g, [g], scatter, flagged) for g in flagged]
    return sorted(out, key=lambda e: -e["z"])


def _scores(units: dict, scatter: dict, z_crit: float) -> dict:
    """``{unit: z}`` of the units (``{name: [groups]}``) above `z_crit`: each unit's log
    residual variance against the units' median, in units of the larger of their robust
    spread and its own sampling sd; none with fewer than :data:`MIN_GROUPS` units."""
    if len(units) < MIN_GROUPS:
        return {}
    names = list(units)
    dof = np.array([max(1, sum(scatter[g][2] - 3 for g in units[u])) for u in names], float)
    v = np.array([sum(scatter[g][1] for g in units[u]) for u in names]) / dof
    logv = np.log(np.maximum(v, 1e-300))
    med = np.median(logv)
    spread = 1.4826 * np.median(np.abs(logv - med))
    z = (logv - med) / np.maximum(spread, np.sqrt(2.0 / dof))
    return {u: float(s) for u, s in zip(names, z) if s > z_crit}


def _entry(name, groups, scatter, z) -> dict:
    ss = sum(scatter[g][1] for g in groups)
    rows = sum(scatter[g][3] for g in groups)
    return {"name": name, "groups": list(groups), "kind": scatter[groups[0]][0],
            "rms_mm": float(np.sqrt(ss / rows)), "z": max(z[g] for g in groups), "rows": rows}


def without_groups(campaign, groups):
    """`campaign` without the rows of `groups` and the spacing rows that name one of them."""
    drop = set(groups)
    keep = [i for i, (k, g) in enumerate(zip(campaign.kind, campaign.group))
            if not (str(g) in drop or (k == "spacing" and drop & set(str(g).split("~"))))]
    return campaign.subset(keep)
