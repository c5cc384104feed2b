"""The symbolic MDH chain: named CasADi functions ``fk(q, p) -> T``.

Inside the chain everything is in millimetres and **radians**: ``q`` is the
joint vector, shape (n,) (every joint's file value times pi/180: a prismatic
joint's mm too, turned back into mm by the chain), and ``p`` the full parameter vector, shape
(5 (n + 1) + m,), ordered as :attr:`symcal.kinematics.model.RobotModel.parameter_names`:
the MDH parameters, then the model's ``m`` joint-error terms, which add
``a sin(k q_j)`` or ``b cos(k q_j)`` to joint ``j``'s angle before its MDH
transform.
The numeric helpers (:meth:`Chain.tool_pose`, :meth:`Chain.flange_pose`) take
the file units (degrees) and evaluate over many poses at once with
``Function.map``.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .model import RobotModel

__all__ = ["Chain", "transform_from_mdh_sx", "params_to_internal", "params_from_internal"]

DEG = np.pi / 180.0


def _angle_mask(n_frames: int, length: int) -> np.ndarray:
    """The angles of a parameter vector: MDH theta, alpha, beta; every joint-error term."""
    mask = np.ones(length, bool)
    mask[:5 * n_frames] = np.tile(np.array([True, False, False, True, True]), n_frames)
    return mask


def params_to_internal(p, n_frames: int) -> np.ndarray:
    """mm/deg parameter vector (or rows of them) -> mm/rad."""
    p = np.array(p, dtype=float)
    p[..., _angle_mask(n_frames, p.shape[-1])] *= DEG
    return p


def params_from_internal(p, n_frames: int) -> np.ndarray:
    """mm/rad parameter vector (or rows of them) -> mm/deg."""
    p = np.array(p, dtype=float)
    p[..., _angle_mask(n_frames, p.shape[-1])] /= DEG
    return p


def transform_from_mdh_sx(q, theta, d, a, alpha, beta):
    """``Rz(theta + q) Tz(d) Tx(a) Rx(alpha) Ry(beta)`` as a 4x4 SX matrix (radians, mm)."""
    ct, st = ca.cos(theta + q), ca.sin(theta + q)
    ca_, sa = ca.cos(alpha), ca.sin(alpha)
    cb, sb = ca.cos(beta), ca.sin(beta)
    # Rz(t) Rx(al) Ry(b), closed form; translation Rz(t) (a, 0, d).
    r00 = ct * cb - st * sa * sb
    r01 = -st * ca_
    r02 = ct * sb + st * sa * cb
    r10 = st * cb + ct * sa * sb
    r11 = ct * ca_
    r12 = st * sb - ct * sa * cb
    r20 = -ca_ * sb
    r21 = sa
    r22 = ca_ * cb
    return ca.vertcat(
        ca.horzcat(r00, r01, r02, a * ct),
        ca.horzcat(r10, r11, r12, a * st),
        ca.horzcat(r20, r21, r22, d),
        ca.horzcat(0, 0, 0, 1),
    )


#: Gravity [m/s^2] of the compliance proxy's torques.
G = 9.81


def gravity_torques_sx(base, q, p, n: int, masses: tuple = ()):
    """Gravity torques [N m] about every joint's axis, at the commanded angles `q`.

    `masses` are :attr:`RobotModel.masses` (point masses in the MDH frames, from
    the URDF's ``<inertial>`` or a model file); without them a documented
    proxy: 1 kg at the middle of every "link", the segment between consecutive
    frame origins of the chain (the last one ends at the tool). Gravity is along
    -z of the base frame. Each compliance ``c_j`` scales its own joint's torque,
    so with the proxy only the torque's shape over the configurations matters.
    """
    T = ca.SX(ca.DM(base))
    origins, axes, frames = [], [], [T]  # joint i turns about z of the frame before it
    for i in range(n):
        origins.append(T[:3, 3])
        axes.append(T[:3, 2])
        T = ca.mtimes(T, transform_from_mdh_sx(q[i], *[p[5 * i + k] for k in range(5)]))
        frames.append(T)
    if masses:
        # (body k, point [m], weight [N]): body k moves with joint k
        points = [(k, (ca.mtimes(frames[k][:3, :3], ca.DM([x, y, z])) + frames[k][:3, 3]) * 1e-3,
                   ca.DM([0.0, 0.0, -G * kg])) for k, kg, x, y, z in masses]
    else:
        tool = ca.mtimes(T, transform_from_mdh_sx(0, *[p[5 * n + k] for k in range(5)]))
        ends = origins + [T[:3, 3], tool[:3, 3]]
        # segment i joins origin i (on joint i+1's axis) to origin i+1: body i+1 (the
        # last, flange to tool, body n)
        points = [(min(i + 1, n), 0.5 * (ends[i] + ends[i + 1]) * 1e-3, ca.DM([0.0, 0.0, -G]))
                  for i in range(n + 1)]
    tau = []
    for j in range(n):  # joint j + 1 carries bodies j + 1 .. n
        moment = sum((ca.cross(pt - origins[j] * 1e-3, w) for k, pt, w in points if k >= j + 1),
                     ca.SX.zeros(3))
        tau.append(ca.dot(axes[j], moment))
    return tau


def joint_angles_sx(q, p, n: int, terms: tuple, base=None, masses: tuple = ()):
    """The joint angles the MDH transforms see: `q` plus the joint-error `terms`.

    `terms` is :attr:`RobotModel.term_spec`; term ``t`` is ``p[5 (n + 1) + t]``.
    A compliance term ``c_j`` adds ``c_j tau_j(q)`` (:func:`gravity_torques_sx`,
    on the chain at the commanded angles).
    """
    q_eff = [q[i] for i in range(n)]
    tau = None
    for t, (j, kind, k) in enumerate(terms):
        if kind == "g":
            if tau is None:
                tau = gravity_torques_sx(np.eye(4) if base is None else base, q, p, n, masses)
            q_eff[j - 1] = q_eff[j - 1] + p[5 * (n + 1) + t] * tau[j - 1]
            continue
        f = ca.sin if kind == "s" else ca.cos
        q_eff[j - 1] = q_eff[j - 1] + p[5 * (n + 1) + t] * f(k * q[j - 1])
    return q_eff


def joint_transform_sx(q, params, prismatic: bool = False):
    """Joint ``i``'s MDH transform at joint value `q` (internal units).

    Revolute: ``Rz(theta + q) Tz(d) Tx(a) Rx(alpha) Ry(beta)``, `q` [rad]. Prismatic:
    ``Rz(theta) Tz(d + q) Tx(a) Rx(alpha) Ry(beta)``, where the internal `q` is the
    file value [mm] times pi/180 (every joint value is converted alike) and is
    turned back into mm here.
    """
    theta, d, a, alpha, beta = params
    if prismatic:
        return transform_from_mdh_sx(0, theta, d + q / DEG, a, alpha, beta)
    return transform_from_mdh_sx(q, theta, d, a, alpha, beta)


@functools.lru_cache(maxsize=32)
def _symbolic(n: int, base_bytes: bytes, terms: tuple = (), masses: tuple = (),
              prismatic: tuple = ()) -> tuple:
    """The symbolic chain of `n` joints on a base frame (its 16 float64 bytes).

    It depends on nothing else of a model but its joint-error `terms` (the
    parameters are symbols), so every :class:`Chain` of the same arm shares
    it: a new identification of an arm already seen in this process skips the
    graph construction.
    """
    base = np.frombuffer(base_bytes, dtype=float).reshape(4, 4)
    q = ca.SX.sym("q", n)
    p = ca.SX.sym("p", 5 * (n + 1) + len(terms))
    q_eff = joint_angles_sx(q, p, n, terms, base, masses)
    T = ca.SX(ca.DM(base))
    prismatic = prismatic or (False,) * n
    for i in range(n):
        T = ca.mtimes(T, joint_transform_sx(q_eff[i], [p[5 * i + k] for k in range(5)],
                                            prismatic[i]))
    flange = T
    link = transform_from_mdh_sx(0, *[p[5 * n + k] for k in range(5)])
    tool = ca.mtimes(T, link)
    return (q, p, flange, tool,
            ca.Function("fk_flange", [q, p], [flange], ["q", "p"], ["T"]),
            ca.Function("tool_link", [p], [link], ["p"], ["T"]),
            ca.Function("fk_tool", [q, p], [tool], ["q", "p"], ["T"]))


class Chain:
    """Symbolic forward kinematics of a :class:`RobotModel`.

    Attributes
    ----------
    fk_flange : casadi.Function
        ``fk_flange(q, p) -> T``, the flange frame (after the last joint).
    fk_tool : casadi.Function
        ``fk_tool(q, p) -> T``, the tool (camera) frame.
    """

    def __init__(self, model: RobotModel):
        self.model = model
        n = model.n_joints
        self.n_joints = n
        self.n_params = model.n_params
        (self.q_sym, self.p_sym, self.flange_sx, self.tool_sx, self.fk_flange, self.tool_link,
         self.fk_tool) = _symbolic(n, np.asarray(model.base, float).tobytes(), model.term_spec,
                                   model.gravity_masses,
                                   model.prismatic if model.joint_types else ())
        self.p_nominal = params_to_internal(model.nominal_vector(), n + 1)

    # -- unit conversion -------------------------------------------------------
    def internal(self, p_file) -> np.ndarray:
        """Full parameter vector in mm/deg -> mm/rad."""
        return params_to_internal(p_file, self.n_joints + 1)

    def external(self, p_internal) -> np.ndarray:
        return params_from_internal(p_internal, self.n_joints + 1)

    # -- numeric evaluation ----------------------------------------------------
    def _evaluate(self, fun: ca.Function, q_deg, p_file) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q_deg, dtype=float)) * DEG
        if q.shape[1] != self.n_joints:
            raise ValueError(f"q must have {self.n_joints} columns, got {q.shape[1]}")
        p = self.p_nominal if p_file is None else self.internal(p_file)
        N = q.shape[0]
        out = np.asarray(fun.map(N)(q.T, p))  # 4 x 4N
        return out.reshape(4, N, 4).transpose(1, 0, 2)

    def tool_pose(self, q_deg, p_file=None) -> np.ndarray:
        """Tool frames for many poses.

        Parameters
        ----------
        q_deg : array_like, shape (n_poses, n_joints), [deg]
        p_file : array_like, shape (n_params,), [mm, deg], optional
            Full parameter vector; the model's nominal one by default.

        Returns
        -------
        T : ndarray, shape (n_poses, 4, 4), [mm]
        """
        return self._evaluate(self.fk_tool, q_deg, p_file)

    def flange_pose(self, q_deg, p_file=None) -> np.ndarray:
        """Flange frames for many poses; see :meth:`tool_pose`."""
        return self._evaluate(self.fk_flange, q_deg, p_file)

    def tool_transform(self, p_file=None) -> np.ndarray:
        """The fixed flange-to-tool transform, shape (4, 4), [mm]."""
        p = self.p_nominal if p_file is None else self.internal(p_file)
        return np.asarray(self.tool_link(p))

    def tool_position_jacobian(self, q_deg, p_file=None) -> np.ndarray:
        """d(tool origin)/d(parameters) for many poses.

        Returns
        -------
        J : ndarray, shape (n_poses, 3, n_params), [mm per mm or per rad]
        """
        if not hasattr(self, "_pos_jac"):
            self._pos_jac = ca.Function("tool_position_jacobian", [self.q_sym, self.p_sym],
                                        [ca.jacobian(self.tool_sx[:3, 3], self.p_sym)],
                                        ["q", "p"], ["J"])
        q = np.atleast_2d(np.asarray(q_deg, dtype=float)) * DEG
        p = self.p_nominal if p_file is None else self.internal(p_file)
        out = np.asarray(self._pos_jac.map(len(q))(q.T, p))  # 3 x (n_params * n_poses)
        return out.reshape(3, len(q), self.n_params).transpose(1, 0, 2)
