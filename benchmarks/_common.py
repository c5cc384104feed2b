"""Shared helpers for the benchmarks: campaigns and the numpy baseline residuals."""

from __future__ import annotations

import statistics
import time

import numpy as np

from symcal.kinematics.chain import Chain
from symcal.fit.identify import Identification, initial_sphere_centres
from symcal.kinematics.reference import fk_numpy, link_transforms


def median_time(fn, repeats=5):
    """Median wall time [s] of `repeats` calls, and the last return value."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


class NumpyResiduals:
    """The identification residuals of :class:`symcal.fit.identify.Identification` in numpy.

    Same decision vector (deviations in mm / mrad, sphere offsets in mm), same
    weighting, computed with :func:`symcal.kinematics.reference.fk_numpy`. ``per_pose``
    evaluates the forward solution pose by pose, as the paper's
    ``F_FC(JA, JP)`` is written; otherwise all poses are evaluated at once.
    """

    def __init__(self, ident: Identification, sigma_point=0.02, sigma_distance=None,
                 per_pose=False):
        c = ident.campaign
        self.ident, self.per_pose = ident, per_pose
        self.chain: Chain = ident.chain
        self.idx = ident.model.identified_index
        self.nid = len(self.idx)
        self.to_int = ident.x_to_internal
        self.C0 = initial_sphere_centres(self.chain, c)
        self.qp = np.radians(c.q[ident.point_rows])
        self.yp = c.xyz[ident.point_rows]
        gidx = {g: k for k, g in enumerate(ident.groups)}
        self.g = np.array([gidx[g] for g in c.group[ident.point_rows]], dtype=int)
        a, b = ident.pairs[:, 0], ident.pairs[:, 1]
        self.q1, self.q2 = np.radians(c.q[a]), np.radians(c.q[b])
        self.y1, self.y2 = c.xyz[a], c.xyz[b]
        self.L = c.length[a]
        self.wp = 1.0 / sigma_point
        self.wd = 1.0 / (np.sqrt(2) * sigma_point if sigma_distance is None else sigma_distance)

    def _fk(self, q, p):
        if not self.per_pose:
            return fk_numpy(q, p)
        return np.array([self._fk_one(qi, p) for qi in q]).reshape(-1, 4, 4)

    @staticmethod
    def _fk_one(q, p):
        T = np.eye(4)
        for i in range(len(q)):
            T = T @ link_transforms(np.array([q[i]]), *p[5 * i:5 * i + 5])[0]
        return T @ link_transforms(np.zeros(1), *p[5 * len(q):5 * len(q) + 5])[0]

    def __call__(self, x):
        p = self.chain.p_nominal.copy()
        p[self.idx] += x[: self.nid] * self.to_int
        C = self.C0 + x[self.nid:].reshape(-1, 3)
        T = self._fk(self.qp, p)
        d = C[self.g] - T[:, :3, 3]
        pred = np.einsum("nji,nj->ni", T[:, :3, :3], d)
        rp = ((pred[:, :2] - self.yp[:, :2]) * self.wp).ravel()
        if len(self.L):
            T1, T2 = self._fk(self.q1, p), self._fk(self.q2, p)
            P1 = np.einsum("nij,nj->ni", T1[:, :3, :3], self.y1) + T1[:, :3, 3]
            P2 = np.einsum("nij,nj->ni", T2[:, :3, :3], self.y2) + T2[:, :3, 3]
            rd = (self.L - np.linalg.norm(P1 - P2, axis=1)) * self.wd
            return np.concatenate([rp, rd])
        return rp
