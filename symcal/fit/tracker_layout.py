"""Where an external instrument's rows (``tracker``, ``tracker_pose``) sit in the NLP.

A :class:`TrackerLayout` is the part of :class:`symcal.fit.layout.Layout` that
holds the stations and targets: their columns in the decision vector (every
target's offset on the flange, 3 unknowns, or 6 for a pose target; then every
station's 6), the (station, target) groups of rows, each mapped in one call,
and their residual rows. The unknowns are increments from a closed-form start
(:func:`symcal.measurements.tracker.initial_tracker_frames`): a target's
offset in mm (a pose target's orientation increment ``Rx Ry Rz`` in mrad), a
station's rotation increment in mrad and translation in mm. The start enters
the NLP as parameters, like the sphere centres' ``C0``.

Per-row sigma: the instrument's accuracy ``a + b * distance`` (:func:`row_sigmas`).
"""

from __future__ import annotations

import numpy as np

from ..measurements.tracker import initial_tracker_frames, rotation_from_quaternion

__all__ = ["TrackerLayout", "row_sigmas", "TARGET_DIM", "RESIDUAL_DIM", "STATION_DIM"]

#: Decision variables of a target, per kind.
TARGET_DIM = {"tracker": 3, "tracker_pose": 6}
#: Residuals of one row, per kind.
RESIDUAL_DIM = {"tracker": 3, "tracker_pose": 6}
#: Decision variables of a station (rotation increment [mrad], translation [mm]).
STATION_DIM = 6


def row_sigmas(xyz, options) -> np.ndarray:
    """The position sigma [mm] of rows measured at `xyz` (m, 3) [mm]: ``a + b * distance``
    from the instrument (its accuracy as data sheets give it)."""
    dist = np.linalg.norm(xyz, axis=1)
    return options.sigma_tracker + options.tracker_ppm * 1e-6 * dist


class TrackerLayout:
    """The stations, targets and row groups of a campaign's tracker rows.

    Parameters
    ----------
    campaign : Campaign
    col0 : int
        The first decision column of the tracker unknowns.
    row0 : int
        The first residual row of the tracker rows.

    Attributes
    ----------
    stations, targets : tuple of str
    target_kind : dict
        ``{target: "tracker" | "tracker_pose"}``.
    target_cols, station_cols : dict
        The first decision column of each target and station.
    groups : list of (kind, rows, station, target, r0)
        Campaign rows of each (station, target) pair and their first residual row.
    n_cols, n_residuals : int
    """

    def __init__(self, campaign, col0: int, row0: int):
        c = self.campaign = campaign
        self.rows = c.tracker_rows
        station, target = c.station_target(self.rows)
        self.stations, self.targets = (c.stations, c.targets) if len(self.rows) else ((), ())
        self.target_kind = {t: str(c.kind[self.rows[np.flatnonzero(target == t)[0]]])
                            for t in self.targets}
        self.pose_targets = [t for t in self.targets if self.target_kind[t] == "tracker_pose"]
        col, self.target_cols, self.station_cols = col0, {}, {}
        for t in self.targets:
            self.target_cols[t] = col
            col += TARGET_DIM[self.target_kind[t]]
        self.n_target_cols = col - col0
        for s in self.stations:
            self.station_cols[s] = col
            col += STATION_DIM
        self.col0, self.n_cols = col0, col - col0
        self.groups, r0 = [], row0
        for s in self.stations:
            for t in self.targets:
                rows = self.rows[(station == s) & (target == t)]
                if len(rows):
                    kind = self.target_kind[t]
                    self.groups.append((kind, rows, s, t, r0))
                    r0 += RESIDUAL_DIM[kind] * len(rows)
        self.row0, self.n_residuals = row0, r0 - row0

    def local_cols(self, station, target) -> np.ndarray:
        """The decision columns of a row's target then station (its local nuisance)."""
        jt, js = self.target_cols[target], self.station_cols[station]
        return np.concatenate([np.arange(jt, jt + TARGET_DIM[self.target_kind[target]]),
                               np.arange(js, js + STATION_DIM)])

    def start(self, chain, campaign, p_file=None) -> dict:
        """The closed-form start ``{"stations": {s: (R, t)}, "targets": {t: (o, O)}}`` of
        `campaign`'s measurements (on the kinematics `p_file`, default the nominal)."""
        if not len(self.rows):
            return {"stations": {}, "targets": {}}
        stations, targets = initial_tracker_frames(chain, campaign, p_file)
        return {"stations": stations, "targets": targets}

    def parameters(self, start) -> list:
        """The start as NLP parameters: stations (12, n_st), target offsets (n_target_cols,),
        pose targets' orientations (9, n_pose)."""
        S = [np.concatenate([start["stations"][s][0].ravel(order="F"), start["stations"][s][1]])
             for s in self.stations]
        O = np.concatenate([np.r_[start["targets"][t][0], np.zeros(3)][:TARGET_DIM[
            self.target_kind[t]]] for t in self.targets]) if self.targets else np.zeros(0)
        R = [start["targets"][t][1].ravel(order="F") for t in self.pose_targets]
        return [np.array(S).T.reshape(12, -1), O, np.array(R).T.reshape(9, -1)]

    def pack(self, xyz, keep, options, start) -> list:
        """Per group ``(Q, Y, W)``: joint angles (n, m) [rad], measurements (3 or 12, m),
        weights (1 or 2, m) (a rejected row weighs 0)."""
        c, out = self.campaign, []
        for kind, rows, *_ in self.groups:
            w = keep[rows] / row_sigmas(xyz[rows], options)
            Y = xyz[rows].T
            if kind == "tracker_pose":
                Rm = rotation_from_quaternion(c.quat[rows])  # (m, 3, 3)
                Y = np.vstack([Y, Rm.transpose(0, 2, 1).reshape(len(rows), 9).T])
                w = np.vstack([w, keep[rows] / np.radians(options.sigma_tracker_angle)])
            out.append((np.radians(c.q[rows]).T, Y, np.atleast_2d(w)))
        return out

    def row_chi2(self, r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(campaign rows, squared weighted residual, dof)`` of every tracker row, from the
        stacked residuals `r` (all rows of the problem)."""
        rows, stat, dof = [], [], []
        for kind, g_rows, *_, r0 in self.groups:
            k = RESIDUAL_DIM[kind]
            block = r[r0:r0 + k * len(g_rows)].reshape(len(g_rows), k)
            rows.append(g_rows)
            stat.append(np.sum(block ** 2, axis=1))
            dof.append(np.full(len(g_rows), k))
        if not rows:
            return np.zeros(0, int), np.zeros(0), np.zeros(0, int)
        return np.concatenate(rows), np.concatenate(stat), np.concatenate(dof)

    def kept_residuals(self, keep) -> int:
        """The number of residual rows of the kept tracker rows."""
        return sum(RESIDUAL_DIM[g[0]] * int(keep[g[1]].sum()) for g in self.groups)
