"""Row functions of the external-instrument kinds, compiled once per model.

One function per kind, ``rj(q, y, d, o, s, S0[, O0], w) -> (r, J)``: the
weighted residual of one row and its Jacobian with respect to the row's local
decision variables ``z = (d, o, s)``: the identified deviations (decision
units: mm, mrad), the target's offset (mm, and mrad for a pose target's
orientation) and the station's increment (mrad, mm). It is generated as C,
compiled and cached like :mod:`symcal.fit.rowfuns`, and mapped over the rows
of every (station, target) group, so the graph does not grow with the rows.
"""

from __future__ import annotations

import subprocess
import warnings

import casadi as ca
import numpy as np

from ..kinematics.compiled import _compile
from ..measurements.tracker import tracker_pose_residual_function, tracker_residual_function

__all__ = ["TrackerRows", "tracker_rows", "TARGET_DIM", "RESIDUAL_DIM", "STATION_DIM"]

#: Decision variables of a target, per kind.
TARGET_DIM = {"tracker": 3, "tracker_pose": 6}
#: Residuals of one row, per kind.
RESIDUAL_DIM = {"tracker": 3, "tracker_pose": 6}
#: Decision variables of a station (rotation increment [mrad], translation [mm]).
STATION_DIM = 6

_memo: dict = {}


class TrackerRows:
    """The compiled ``rj`` functions of the tracker kinds for one model.

    Attributes
    ----------
    rj : dict
        ``{kind: casadi.Function}``.
    compiled : bool
    """

    def __init__(self, chain, x_to_internal, compiled: bool = True):
        model = chain.model
        idx, nid = model.identified_index, len(model.identified_index)
        S = np.zeros((chain.n_params, nid))
        S[idx, np.arange(nid)] = x_to_internal
        d = ca.SX.sym("d", nid)
        p = ca.DM(chain.p_nominal) + ca.mtimes(ca.DM(S), d)
        n = chain.n_joints
        q, s, S0 = ca.SX.sym("q", n), ca.SX.sym("s", 6), ca.SX.sym("S0", 12)
        s_int = ca.vertcat(1e-3 * s[:3], s[3:])
        self.rj = {}
        # position target
        y, o, w = ca.SX.sym("y", 3), ca.SX.sym("o", 3), ca.SX.sym("w")
        r = w * tracker_residual_function(chain)(q, y, p, o, s_int, S0)
        self.rj["tracker"] = ca.Function(
            "tracker_rj", [q, y, d, o, s, S0, w], [r, ca.jacobian(r, ca.vertcat(d, o, s))],
            ["q", "y", "d", "o", "s", "S0", "w"], ["r", "J"])
        # pose target
        y, o, O0, w = ca.SX.sym("y", 12), ca.SX.sym("o", 6), ca.SX.sym("O0", 9), ca.SX.sym("w", 2)
        o_int = ca.vertcat(o[:3], 1e-3 * o[3:])
        r = tracker_pose_residual_function(chain)(q, y, p, o_int, s_int, S0, O0)
        r = ca.vertcat(w[0] * r[:3], w[1] * r[3:])
        self.rj["tracker_pose"] = ca.Function(
            "tracker_pose_rj", [q, y, d, o, s, S0, O0, w],
            [r, ca.jacobian(r, ca.vertcat(d, o, s))],
            ["q", "y", "d", "o", "s", "S0", "O0", "w"], ["r", "J"])
        self.compiled = False
        if compiled:
            self._load(f"tracker_{n}j_{nid}p")
        self._maps: dict = {}

    def _load(self, tag):
        try:
            so = _compile(list(self.rj.values()), tag)
        except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
            warnings.warn(f"symcal: compiling the tracker row functions failed ({exc}); using "
                          "CasADi's SX virtual machine (same results, slower)", RuntimeWarning,
                          stacklevel=3)
            return
        self.rj = {k: ca.external(f.name(), str(so)) for k, f in self.rj.items()}
        self.compiled = True

    def mapped(self, kind: str, m: int) -> ca.Function:
        """The `kind` function mapped over `m` rows (built once per size)."""
        key = (kind, m)
        if key not in self._maps:
            self._maps[key] = self.rj[kind].map(m)
        return self._maps[key]


def tracker_rows(chain, x_to_internal, compiled: bool = True) -> TrackerRows:
    """:class:`TrackerRows` of `chain`'s model, memoised by its kinematic content."""
    m = chain.model
    key = (m.kinematic_key, m.identified, tuple(np.asarray(x_to_internal).tolist()), compiled)
    if key not in _memo:
        _memo[key] = TrackerRows(chain, x_to_internal, compiled)
    return _memo[key]
