"""Data packing: where every row of a campaign sits in the NLP and in the residual vector.

A :class:`Layout` is the campaign's structure, fixed when the problem is
built: the sphere and socket groups and their rows, the distance pairs, the
spacings, and the order of the residuals. :meth:`Layout.pack` turns numbers
(joint angles, measurements, the kept rows, the sigmas, the prior precision)
into the inputs of every mapped call and the flat NLP parameter vector, so a
new noise draw or a rejected row only changes parameter values.
"""

from __future__ import annotations

import numpy as np

from ..measurements.campaign import Campaign
from .tracker_layout import TrackerLayout

__all__ = ["Layout", "sigma_of"]


def sigma_of(kind: str, options) -> float:
    """The sigma [mm] of one row of `kind` under `options` (a :class:`SolveOptions`)."""
    return {"point": options.sigma_point, "contact": options.sigma_contact,
            "distance": options.sigma_distance_value, "spacing": options.sigma_spacing}[kind]


class Layout:
    """The structure of one campaign as the NLP sees it.

    Attributes
    ----------
    point_rows, contact_rows : ndarray of int
        Campaign rows of each kind.
    pairs : ndarray, shape (n_pairs, 2)
        Campaign rows of each distance pair.
    spacings : list of (row, group_a, group_b, length)
    groups, group_kind : tuple of str
        The sphere and socket groups (their centres are decision variables)
        and the kind of each.
    group_rows : list of ndarray
        Campaign rows of each group.
    n_residuals : int
        Rows of the Jacobian: point rows (x, y), contact rows (x, y, z),
        distance pairs, spacings, in this order (``row0`` gives each start).
    """

    def __init__(self, campaign: Campaign, nid: int):
        self.campaign, self.nid = campaign, nid
        self.point_rows = campaign.point_rows
        self.contact_rows = np.flatnonzero(campaign.kind == "contact")
        self.pairs = campaign.distance_pairs
        self.spacings = campaign.spacing_pairs()
        self.centre_groups = campaign.centre_groups
        self.groups = tuple(g for _, g in self.centre_groups)
        self.group_kind = tuple(k for k, _ in self.centre_groups)
        gidx = {g: k for k, g in enumerate(self.groups)}
        #: campaign row indices of each group's rows
        self.group_rows = [np.flatnonzero((campaign.group == g) & (campaign.kind == k))
                           for k, g in self.centre_groups]
        rows_of = {"point": self.point_rows, "contact": self.contact_rows}
        #: position of each group's rows among the rows of its kind
        self.pos = [np.searchsorted(rows_of[k], rows)
                    for k, rows in zip(self.group_kind, self.group_rows)]
        self.spacing_idx = [(i, gidx[a], gidx[b], L) for i, a, b, L in self.spacings]
        n_cam = (2 * len(self.point_rows) + 3 * len(self.contact_rows)
                 + len(self.pairs) + len(self.spacings))
        #: the stations and targets of the tracker rows: columns and residuals after the rest
        self.tracker = TrackerLayout(campaign, nid + 3 * len(self.groups), n_cam)
        self.nx = nid + 3 * len(self.groups) + self.tracker.n_cols
        self.n_residuals = n_cam + self.tracker.n_residuals
        self.row0 = {"point": 0, "contact": 2 * len(self.point_rows),
                     "distance": 2 * len(self.point_rows) + 3 * len(self.contact_rows)}
        self.row0["spacing"] = self.row0["distance"] + len(self.pairs)
        self.row0["tracker"] = n_cam
        #: each row's own lateral std [mm] (0 where none), or None: the campaign carries none
        self.std_xy = campaign.row_std(0) if campaign.std is not None else None

    def pack(self, xyz, keep, options, C0, precision, with_prior: bool, T0=None) -> dict:
        """Numeric inputs of every mapped call, and the flat NLP parameter vector.

        `precision` is the prior precision of every decision variable, shape
        (nx,); it enters the parameter vector when `with_prior` (the model has
        a prior). `T0` is the tracker rows' start (:meth:`TrackerLayout.start`).
        """
        c = self.campaign
        groups = []
        for kind, rows in zip(self.group_kind, self.group_rows):
            groups.append((np.radians(c.q[rows]).T, xyz[rows].T,
                           (keep[rows] / self.sigma_rows(kind, options, rows))[None, :]))
        dist = None
        if len(self.pairs):
            a, b = self.pairs[:, 0], self.pairs[:, 1]
            wd = (keep[a] & keep[b]) / self.sigma_rows("distance", options)
            dist = (np.radians(c.q[a]).T, xyz[a].T, np.radians(c.q[b]).T, xyz[b].T,
                    c.length[a][None, :], wd[None, :])
        spacing = None
        if self.spacing_idx:
            rows = np.array([i for i, *_ in self.spacing_idx])
            spacing = (c.length[rows][None, :], (keep[rows] / options.sigma_spacing)[None, :])
        parts = [C0.T] + [a for g in groups for a in g] + (list(dist) if dist else []) \
            + (list(spacing) if spacing else [])
        tracker = None
        if self.tracker.groups:
            tracker = (self.tracker.parameters(T0), self.tracker.pack(xyz, keep, options, T0))
            parts += tracker[0] + [a for g in tracker[1] for a in g]
        if with_prior:
            parts.append(precision[:self.nid])
        P = np.concatenate([np.asarray(p, float).reshape(-1, order="F") for p in parts])
        return {"groups": groups, "distance": dist, "spacing": spacing, "C0": C0, "P": P,
                "prior": precision, "tracker": tracker, "T0": T0}

    def sigma_rows(self, kind, options, rows=None):
        """The sigma [mm] of each residual row of `kind`: the kind's sigma, combined in
        quadrature with each measured row's own std when the campaign has one.

        `rows` (campaign rows) for point and contact rows, default all of the kind;
        distance: one per pair (the two ends' lateral stds both count); a scalar where
        the campaign carries no std.
        """
        sigma = sigma_of(kind, options)
        s = self.std_xy
        if s is None or kind in ("contact", "spacing"):
            return sigma
        if kind == "distance":
            return np.sqrt(sigma ** 2 + s[self.pairs[:, 0]] ** 2 + s[self.pairs[:, 1]] ** 2)
        rows = self.point_rows if rows is None else rows
        return np.sqrt(sigma ** 2 + s[rows] ** 2)

    def to_mm(self, kind, r_weighted, options):
        """Weighted residuals of `kind` (all its rows, kept) back in mm."""
        s = self.sigma_rows(kind, options)
        return r_weighted * (s[:, None] if np.ndim(s) and np.ndim(r_weighted) == 2 else s)

    def stack(self, res) -> np.ndarray:
        """The residuals of :meth:`Problem.evaluate` (``{kind: rows}``) as one vector, in
        the rows of its Jacobian."""
        r = np.zeros(self.n_residuals)
        for kind, v in res.items():
            v = np.asarray(v).ravel()
            r[self.row0[kind]: self.row0[kind] + len(v)] = v
        return r

    def contact_span(self):
        """``(first row, number of rows, mask of the other rows)`` of the contact residuals
        in the rows of the Jacobian."""
        c0, nc = self.row0["contact"], 3 * len(self.contact_rows)
        other = np.ones(self.n_residuals, bool)
        other[c0:c0 + nc] = False
        return c0, nc, other

    def kept(self, keep) -> dict:
        """Which residual rows of each kind are kept (a distance pair: both rows)."""
        return {"point": keep[self.point_rows], "contact": keep[self.contact_rows],
                "distance": (np.all(keep[self.pairs], axis=1) if len(self.pairs)
                             else np.zeros(0, bool)),
                "spacing": keep[self.campaign.spacing_rows]}

    def n_used(self, keep) -> int:
        """Residual rows of the kept rows (a distance pair: both its rows kept)."""
        k = self.kept(keep)
        return (2 * int(k["point"].sum()) + 3 * int(k["contact"].sum())
                + int(k["distance"].sum()) + int(k["spacing"].sum())
                + self.tracker.kept_residuals(keep))
