"""Initial centres of the free spheres and sockets (the paper's Fig. 7 for spheres)."""

from __future__ import annotations

import numpy as np

from .campaign import Campaign
from ..kinematics.chain import Chain

__all__ = ["initial_sphere_centres"]


def _closest_point_of_lines(o1, d1, o2, d2):
    """Midpoint of the common perpendicular of two lines (the paper's Fig. 7)."""
    w = o1 - o2
    a, b, c = d1 @ d1, d1 @ d2, d2 @ d2
    d, e = d1 @ w, d2 @ w
    den = a * c - b * b
    if den < 1e-12:
        return 0.5 * (o1 + o2)
    s = (b * e - c * d) / den
    t = (a * e - b * d) / den
    return 0.5 * ((o1 + s * d1) + (o2 + t * d2))


def initial_sphere_centres(chain: Chain, campaign: Campaign, p_file=None) -> np.ndarray:
    """Initial centres [mm] of every free-centre group, shape (n_groups, 3).

    Groups come in the order of :attr:`Campaign.centre_groups`. For a sphere,
    the two optical axes (shifted by the measured centring error) that are
    furthest from parallel are intersected in the least-squares sense: the
    midpoint of their common perpendicular (the paper's Fig. 7). For a
    socket, the mean contact point of its rows.
    """
    out = []
    for kind, g in campaign.centre_groups:
        rows = np.flatnonzero((campaign.group == g) & (campaign.kind == kind))
        if kind == "contact":
            T = chain.tool_pose(campaign.q[rows], p_file)
            P = np.einsum("nij,nj->ni", T[:, :3, :3], campaign.xyz[rows]) + T[:, :3, 3]
            out.append(P.mean(axis=0))
            continue
        rows = rows[:: max(1, len(rows) // 100)]
        T = chain.tool_pose(campaign.q[rows], p_file)
        xy0 = np.column_stack([campaign.xyz[rows, :2], np.zeros(len(rows))])
        o = np.einsum("nij,nj->ni", T[:, :3, :3], xy0) + T[:, :3, 3]
        d = T[:, :3, 2]
        cross = np.linalg.norm(np.cross(d[:, None, :], d[None, :, :]), axis=-1)
        i, j = np.unravel_index(np.argmax(cross), cross.shape)
        out.append(_closest_point_of_lines(o[i], d[i], o[j], d[j]))
    return np.array(out).reshape(-1, 3)


#: Residuals per row of each kind with a free centre.
_DIM = {"point": 2, "contact": 3}
