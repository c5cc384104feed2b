"""Per-observation CasADi functions of the identification, compiled once per model.

For each measurement kind, symbolic SX functions of one observation give its
contribution to the least-squares objective ``f_i = 0.5 |w r_i|^2``, its
gradient ``g_i`` and Hessian ``H_i`` with respect to the local decision
variables ``z_i`` (the identified deviations and, for a point row, its sphere
centre), and the weighted residual with its Jacobian. The NLP maps them over
the rows of a campaign (``Function.map`` with a summing reduction), so the
graph does not grow with the number of rows.

Because these functions depend only on the model (its nominal values and the
identified set), they are generated as C, compiled with the system C compiler
and cached on disk (``$SYMCAL_CACHE`` or ``~/.cache/symcal``), keyed by a hash
of the source. A missing or failing compiler falls back to CasADi's SX virtual
machine with a warning: the same numbers, about five times slower.

Local variables: ``d`` are the identified deviations in decision units (mm
for lengths, mrad for angles); ``c`` is the sphere centre [mm]; ``w`` the
row weight ``1 / sigma`` (0 for a rejected row).
"""

from __future__ import annotations

import subprocess
import warnings

import casadi as ca
import numpy as np

from ..kinematics.compiled import _compile, cache_dir, compiled_functions, padded_map
from ..measurements.constraints import (contact_residual_function, distance_residual_function,
                          point_residual_function)
from ..measurements.tracker import tracker_pose_residual_function, tracker_residual_function

__all__ = ["RowFunctions", "row_functions", "decision_units", "cache_dir", "compiled_functions", "KINDS",
           "padded_map"]

#: The measurement kinds that have row functions.
KINDS = ("point", "distance", "contact", "tracker", "tracker_pose")
#: The kinds built when none are named.
CAMERA_KINDS = ("point", "distance", "contact")
#: One letter per kind in the compiled library's name.
_CODE = {"point": "p", "distance": "d", "contact": "c", "tracker": "t", "tracker_pose": "o"}

_memo: dict = {}


class RowFunctions:
    """The row functions of one model.

    Parameters
    ----------
    chain : Chain
    x_to_internal : ndarray, shape (n_identified,)
        Decision unit -> internal unit (1 for mm, 1e-3 for mrad -> rad).
    compiled : bool
        Generate and compile C (cached); False uses the SX virtual machine.

    Attributes
    ----------
    point, distance, contact, tracker, tracker_pose : dict
        ``{"f", "fg", "fgh", "rj"}`` -> casadi.Function (``"fgh_exact"``
        on demand through :meth:`exact`).
    compiled : bool
        Whether the functions run as compiled code.
    """

    def __init__(self, chain, x_to_internal, compiled: bool = True, kinds=CAMERA_KINDS):
        model = chain.model
        self.kinds = tuple(k for k in KINDS if k in kinds)
        idx = model.identified_index
        nid = len(idx)
        n = model.n_joints
        S = np.zeros((chain.n_params, nid))
        S[idx, np.arange(nid)] = x_to_internal
        d = ca.SX.sym("d", nid)
        p = ca.DM(chain.p_nominal) + ca.mtimes(ca.DM(S), d)
        w = ca.SX.sym("w")
        q, y, c = ca.SX.sym("q", n), ca.SX.sym("y", 3), ca.SX.sym("c", 3)
        q2, y2, L = ca.SX.sym("q2", n), ca.SX.sym("y2", 3), ca.SX.sym("L")
        rp = w * point_residual_function(chain)(q, y, p, c)
        rd = w * distance_residual_function(chain)(q, y, q2, y2, L, p)
        rc = w * contact_residual_function(chain)(q, y, p, c)
        self._sym = {
            "point": ([q, y, d, c, w], ["q", "y", "d", "c", "w"], rp, ca.vertcat(d, c)),
            "distance": ([q, y, q2, y2, L, d, w], ["q1", "y1", "q2", "y2", "L", "d", "w"], rd, d),
            "contact": ([q, y, d, c, w], ["q", "y", "d", "c", "w"], rc, ca.vertcat(d, c)),
        }
        if {"tracker", "tracker_pose"} & set(self.kinds):
            self._sym.update(_tracker_symbols(chain, q, d, p))
        # Only the kinds a campaign has are built and compiled: a contact campaign
        # compiles a third of the code.
        self._sym = {k: v for k, v in self._sym.items() if k in self.kinds}
        self.point, self.distance, self.contact, self.tracker, self.tracker_pose = \
            {}, {}, {}, {}, {}
        for kind, (ins, names, r, z) in self._sym.items():
            J = ca.jacobian(r, z)
            f = 0.5 * ca.sumsqr(r)
            g = ca.mtimes(J.T, r)
            out = getattr(self, kind)
            out["f"] = ca.Function(f"{kind}_f", ins, [f], names, ["f"])
            out["fg"] = ca.Function(f"{kind}_fg", ins, [f, g], names, ["f", "g"])
            out["fgh"] = ca.Function(f"{kind}_fgh", ins, [f, g, ca.mtimes(J.T, J)], names,
                                     ["f", "g", "H"])
            out["rj"] = ca.Function(f"{kind}_rj", ins, [r, J], names, ["r", "J"])
        self.compiled = False
        self._tag = (f"rows_{model.n_joints}j_{nid}p"
                     + ("" if self.kinds == CAMERA_KINDS else
                        "_" + "".join(_CODE[k] for k in self.kinds)))
        if compiled:
            funcs = [f for kind in self.kinds for f in getattr(self, kind).values()]
            # The f functions need their Jacobian in the library: the NLP's own
            # derivative machinery asks for it once at construction.
            funcs += [getattr(self, kind)["f"].jacobian() for kind in self.kinds]
            self._load(funcs, self._tag, ["f", "fg", "fgh", "rj"])

    def _load(self, funcs, tag, keys):
        try:
            so = _compile(funcs, tag)
        except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
            warnings.warn(f"symcal: compiling the row functions failed ({exc}); using CasADi's "
                          "SX virtual machine (same results, slower)", RuntimeWarning, stacklevel=3)
            return False
        for kind in self.kinds:
            table = getattr(self, kind)
            for k in keys:
                if k in table:
                    table[k] = ca.external(f"{kind}_{k}", str(so))
        self.compiled = True
        return True

    def exact(self, kind: str) -> ca.Function:
        """``f, g, H`` with the exact second derivative of one row (built on demand)."""
        table = getattr(self, kind)
        if "fgh_exact" not in table:
            for k, (ins, names, r, z) in self._sym.items():
                f = 0.5 * ca.sumsqr(r)
                H, g = ca.hessian(f, z)
                getattr(self, k)["fgh_exact"] = ca.Function(f"{k}_fgh_exact", ins, [f, g, H],
                                                            names, ["f", "g", "H"])
            if self.compiled:
                self._load([getattr(self, k)["fgh_exact"] for k in self.kinds],
                           self._tag + "_exact", ["fgh_exact"])
        return table["fgh_exact"]


def _tracker_symbols(chain, q, d, p) -> dict:
    """The external-instrument kinds' ``(inputs, names, weighted residual, local unknowns)``.

    A row's local unknowns are ``(d, o, s)``: the deviations, the target's offset (mm; a
    pose target's orientation increment too, mrad) and the station's increment from its
    closed-form start ``S0`` (rotation mrad, translation mm); see
    :mod:`symcal.measurements.tracker`.
    """
    s, S0 = ca.SX.sym("s", 6), ca.SX.sym("S0", 12)
    s_int = ca.vertcat(1e-3 * s[:3], s[3:])
    y, o, w = ca.SX.sym("y", 3), ca.SX.sym("o", 3), ca.SX.sym("w")
    r = w * tracker_residual_function(chain)(q, y, p, o, s_int, S0)
    out = {"tracker": ([q, y, d, o, s, S0, w], ["q", "y", "d", "o", "s", "S0", "w"], r,
                       ca.vertcat(d, o, s))}
    y, o, O0, w = ca.SX.sym("y", 12), ca.SX.sym("o", 6), ca.SX.sym("O0", 9), ca.SX.sym("w", 2)
    r = tracker_pose_residual_function(chain)(q, y, p, ca.vertcat(o[:3], 1e-3 * o[3:]), s_int,
                                              S0, O0)
    r = ca.vertcat(w[0] * r[:3], w[1] * r[3:])
    out["tracker_pose"] = ([q, y, d, o, s, S0, O0, w], ["q", "y", "d", "o", "s", "S0", "O0", "w"],
                           r, ca.vertcat(d, o, s))
    return out


def decision_units(model) -> tuple[np.ndarray, np.ndarray]:
    """``(x_to_internal, x_to_file)`` of the identified parameters' decision variables.

    A decision variable is a deviation in mm for a length and in mrad for an
    angle (all of order 0.1-10); multiply by ``x_to_internal`` for mm / rad
    (what the row functions take) and by ``x_to_file`` for mm / deg.
    """
    is_angle = np.array([model.is_angle(n) for n in model.identified])
    return np.where(is_angle, 1e-3, 1.0), np.where(is_angle, 1e-3 / np.radians(1.0), 1.0)


def row_functions(chain, x_to_internal, compiled: bool = True, kinds=CAMERA_KINDS) -> RowFunctions:
    """Row functions of `kinds` for `chain`'s model, memoised by the model's kinematic
    content (a memoised set of more kinds serves too)."""
    m = chain.model
    base = (m.kinematic_key, m.identified, tuple(np.asarray(x_to_internal).tolist()), compiled)
    want = set(kinds)
    for key, rows in _memo.items():
        if key[:4] == base and want <= set(rows.kinds):
            return rows
    key = (*base, tuple(k for k in KINDS if k in want))
    _memo[key] = RowFunctions(chain, x_to_internal, compiled, kinds)
    return _memo[key]
