"""Residual models, one per measurement kind, as per-observation CasADi functions.

All take the full internal parameter vector ``p`` [mm, rad] and joint angles
``q`` [rad]; measurements are in the camera frame [mm].

- ``point(q, y, p, c) -> r`` (2,): the (x, y) of the sphere centre ``c``
  (base frame) predicted in the camera frame, minus the measured (x, y): the
  paper's Eq. 7. The stand-off z is not used.
- ``distance(q1, y1, q2, y2, L, p) -> r`` (1,): ``L - |T1 y1 - T2 y2|``,
  the paper's Eq. 10.
- ``contact(q, y, p, c) -> r`` (3,): the contact point ``T y`` (``y`` an
  offset in the tool frame, normally 0) minus the socket centre ``c``, in
  the base frame.
"""

from __future__ import annotations

import casadi as ca

from ..kinematics.chain import Chain

__all__ = ["point_residual_function", "distance_residual_function", "contact_residual_function",
           "sphere_in_base"]


def sphere_in_base(T, y):
    """Base-frame position of a camera-frame point ``y`` seen from tool frame ``T``."""
    return ca.mtimes(T[:3, :3], y) + T[:3, 3]


def point_residual_function(chain: Chain) -> ca.Function:
    q = ca.SX.sym("q", chain.n_joints)
    p = ca.SX.sym("p", chain.n_params)
    y = ca.SX.sym("y", 3)
    c = ca.SX.sym("c", 3)
    T = chain.fk_tool(q, p)
    pred = ca.mtimes(T[:3, :3].T, c - T[:3, 3])
    r = pred[:2] - y[:2]
    return ca.Function("point_residual", [q, y, p, c], [r], ["q", "y", "p", "c"], ["r"])


def distance_residual_function(chain: Chain) -> ca.Function:
    q1 = ca.SX.sym("q1", chain.n_joints)
    q2 = ca.SX.sym("q2", chain.n_joints)
    y1 = ca.SX.sym("y1", 3)
    y2 = ca.SX.sym("y2", 3)
    L = ca.SX.sym("L")
    p = ca.SX.sym("p", chain.n_params)
    P1 = sphere_in_base(chain.fk_tool(q1, p), y1)
    P2 = sphere_in_base(chain.fk_tool(q2, p), y2)
    r = L - ca.norm_2(P1 - P2)
    return ca.Function("distance_residual", [q1, y1, q2, y2, L, p], [r],
                       ["q1", "y1", "q2", "y2", "L", "p"], ["r"])


def contact_residual_function(chain: Chain) -> ca.Function:
    q = ca.SX.sym("q", chain.n_joints)
    p = ca.SX.sym("p", chain.n_params)
    y = ca.SX.sym("y", 3)
    c = ca.SX.sym("c", 3)
    r = sphere_in_base(chain.fk_tool(q, p), y) - c
    return ca.Function("contact_residual", [q, y, p, c], [r], ["q", "y", "p", "c"], ["r"])
