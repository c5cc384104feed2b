"""Held-out evaluation of contact data, and splitting a campaign into train and test rows.

For a model and a set of contact rows, with ``x_i`` the contact point from
forward kinematics and ``m_h`` the mean of the rows of socket ``h``
(``../shared/data/mukca/README.md``):

- **consistency**: RMS over rows of ``|x_i - m_h|``, per socket and pooled (mm);
- **spacing error**: ``| |m_a - m_b| - L |`` per spacing row (one plate
  position), and its mean (mm).
"""

from __future__ import annotations

import numpy as np

from ..measurements.campaign import Campaign
from ..kinematics.chain import Chain
from ..errors import InputError

__all__ = ["evaluate_contacts", "split_campaign", "position_of"]


def position_of(group: str) -> str:
    """The plate position of a socket group ``position/h``."""
    return str(group).rpartition("/")[0] or str(group)


def evaluate_contacts(model, campaign: Campaign) -> dict:
    """Consistency and spacing error of `model` on the contact rows of `campaign`.

    Returns
    -------
    dict
        ``consistency_rms_mm`` (pooled), ``per_socket`` ``{group: {rms_mm, rows}}``,
        ``spacing`` ``{spacing group: error_mm}``, ``spacing_mean_mm``, ``rows``.
    """
    rows = np.flatnonzero(campaign.kind == "contact")
    if not len(rows):
        kinds = ", ".join(sorted({str(k) for k in campaign.kind}))
        raise InputError(f"{campaign.source}: no contact rows to evaluate (its rows: {kinds}); "
                         "evaluate takes contact or tracker rows; a camera campaign is judged "
                         "by symcal verify (gauge and configuration protocols)")
    campaign.validate(model.n_joints)
    T = Chain(model).tool_pose(campaign.q[rows])
    x = np.einsum("nij,nj->ni", T[:, :3, :3], campaign.xyz[rows]) + T[:, :3, 3]
    groups = campaign.group[rows]
    per, sq, means = {}, [], {}
    for g in campaign.contact_groups:
        sel = groups == g
        m = x[sel].mean(axis=0)
        e2 = np.sum((x[sel] - m) ** 2, axis=1)
        means[g] = m
        per[g] = {"rms_mm": float(np.sqrt(e2.mean())), "rows": int(sel.sum())}
        sq.append(e2)
    spacing = {}
    for _, a, b, L in campaign.spacing_pairs():
        spacing[f"{a}~{b}"] = float(abs(np.linalg.norm(means[a] - means[b]) - L))
    return {"consistency_rms_mm": float(np.sqrt(np.concatenate(sq).mean())),
            "per_socket": per, "spacing": spacing,
            "spacing_mean_mm": float(np.mean(list(spacing.values()))) if spacing else None,
            "rows": int(len(rows))}


def split_campaign(campaign: Campaign, train: float = 0.7, seed: int = 0,
                   leave_out: str | None = None, fit_on: str | None = None):
    """Train and test campaigns.

    By default every group is split at random, `train` of its rows for
    training (a distance pair stays whole). With `leave_out`, the groups of
    that plate position are the test set and the others the training set;
    with `fit_on`, the reverse. Spacing rows go to both sides whose sockets
    they join. For tracker rows a position is a station (``STATION/TARGET``): leave one
    out to hold out a session; the random split is per (station, target) group.

    Parameters
    ----------
    campaign : Campaign
        The recorded rows.
    train : float
        Share of each group's rows for training (0..1).
    seed : int
        Seed of the random split.
    leave_out, fit_on : str, optional
        A plate position (the part of a group's name before ``/``).

    Returns
    -------
    train, test : Campaign
    """
    c = campaign
    if leave_out is not None and fit_on is not None:
        raise InputError("give --leave-out or --fit-on, not both")
    positions = sorted({position_of(g) for g in c.contact_groups + c.sphere_groups}
                       | set(c.stations))
    is_train = np.zeros(c.n_rows, bool)
    rng = np.random.default_rng(seed)
    held = leave_out if leave_out is not None else fit_on
    if held is not None:
        if held not in positions:
            raise InputError(f"no position {held!r} in {c.source} (positions: "
                             f"{', '.join(positions)})")
        pos = np.array([position_of(g) for g in c.group])
        is_train = (pos != held) if leave_out is not None else (pos == held)
    else:
        if not 0 < train < 1:
            raise InputError(f"--train must be a fraction in (0, 1), got {train}")
        for kind, g in c.centre_groups:
            rows = np.flatnonzero((c.group == g) & (c.kind == kind))
            k = int(round(train * len(rows)))
            k = min(max(k, 3 if kind == "point" else 2), len(rows) - 2)
            is_train[rng.permutation(rows)[:k]] = True
        for a, b in c.distance_pairs:
            is_train[[a, b]] = rng.uniform() < train
        for g in dict.fromkeys(c.group[c.tracker_rows]):
            rows = np.flatnonzero(c.group == g)
            k = min(max(int(round(train * len(rows))), 3), len(rows) - 1)
            is_train[rng.permutation(rows)[:k]] = True
    train_rows = np.flatnonzero(is_train & (c.kind != "spacing"))
    test_rows = np.flatnonzero(~is_train & (c.kind != "spacing"))

    def with_spacings(rows):
        groups = set(map(str, c.group[rows]))
        keep = [i for i, a, b, _ in c.spacing_pairs() if a in groups and b in groups]
        return c.subset(np.sort(np.concatenate([rows, np.array(keep, int)])))

    return with_spacings(train_rows), with_spacings(test_rows)
