"""URDF -> MDH model, exactly: the chain of revolute and prismatic joints between a base
link and a tip link.

The joint axes at q = 0 are taken from the URDF (parsed with ``yourdfpy``),
and each consecutive pair becomes one MDH transform
``Rz(theta + q) Tz(d) Tx(a) Rx(alpha) Ry(beta)`` (DESIGN.md):

- axes that are not (near-)parallel: classic DH along their common normal,
  ``beta = 0``;
- (near-)parallel axes, within :data:`PARALLEL_DEG`: Hayati's form, ``d = 0``
  and the small tilt in ``alpha`` and ``beta``, so that a tiny misalignment
  does not throw the common normal far away.

The transform from the base link to the first MDH frame (z along joint 1)
goes into the model's fixed ``base``. The tip becomes the tool:

- ``tool="point"`` (a ball or probe tip): the last frame is parallel to the
  last joint, and the tip's offset from it is ``(a_n, a_{n+1}, d_n + d_{n+1})``
  in Cartesian form (tool ``theta = 90``), so no polar singularity arises for
  a tip on the flange axis. Its orientation is not modelled;
- ``tool="frame"`` (a camera or any 6-D tool): the last frame's z is the
  tool's z, and the tool is ``Rz(theta) Tz(d)`` from it.

Fixed joints fold into their neighbours; side branches (fingers) are not on
the chain and are ignored. A continuous joint is a revolute joint with the
limits [-360, 360] deg. A prismatic joint (a rail, a torso lift) is the MDH
transform ``Rz(theta) Tz(d + q) Tx(a) Rx(alpha) Ry(beta)`` about the same axis
line (its value ``q`` and limits in mm, the URDF's metres times 1000): only its
axis direction is physical, so the line through its URDF origin is taken, and
the selection (:mod:`symcal.analysis.selection`) finds numerically what its
position leaves unidentifiable. Floating and planar joints, and mimic joints
on the chain, are refused.

Every function takes a URDF path, a xacro path (expanded with its defaults)
or a :class:`UrdfSource` (a xacro with ``--xacro-arg`` and ``--package-path``);
only ``<robot>``'s own links and joints are read (:mod:`._urdfsource`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ._urdfxml import (M_TO_MM, MOVING, UrdfChain, UrdfSource, _load, _mdh, _rz,
                       chain_from_urdf, urdf_source)
from ..errors import InputError
from ..kinematics.model import KINDS, RobotModel

__all__ = ["UrdfChain", "UrdfSource", "urdf_source", "chain_from_urdf", "model_from_urdf",
           "PARALLEL_DEG", "urdf_fk", "candidate_parameters", "expanded_urdf"]

#: Consecutive joint axes closer to parallel than this use the beta form.
PARALLEL_DEG = 5.0
#: Deviation bound [mm] of the tool offsets of an imported model.
TOOL_BOUND_MM = 25.0
#: Prior sd of the arm's deviations in an imported model [mm] and [deg]
#: (manufacturing tolerances). Chosen by cross-validation over single plate
#: positions of the MUKCa Pandas (``studies/mukca_prior.py``): tighter priors
#: extrapolate from one position 1-3% better than the 0.6 mm / 0.3 deg that the
#: authors' own calibrated URDFs deviate by (within 1.6 standard errors). Any
#: tighter, and a robot fitted on the authors' position gets worse than the
#: authors' URDF (panda_6 at 0.3 / 0.2; panda_4 of the public set at 0.4 / 0.2).
PRIOR_LENGTH_MM, PRIOR_ANGLE_DEG = 0.4, 0.25
def _unit(v):
    return v / np.linalg.norm(v)


def _mdh_step(F, o_next, z_next, parallel_deg):
    """One MDH transform from frame F (4x4, z = this joint's axis) to the frame whose z is
    the line (o_next, z_next). Returns (theta, d, a, alpha, beta) [rad, mm] and the new frame.
    """
    R, o = F[:3, :3], F[:3, 3]
    x0, z0 = R[:, 0], R[:, 2]
    cross = np.cross(z0, z_next)
    sin_ang = np.linalg.norm(cross)
    angle = np.degrees(np.arctan2(sin_ang, abs(z0 @ z_next)))
    if angle > parallel_deg:
        # Classic DH along the common normal of the two (skew or intersecting) lines.
        x1 = cross / sin_ang
        w = o_next - o
        # Feet of the common normal: o + t z0 and o_next + s z_next.
        b = z0 @ z_next
        den = 1 - b * b
        t = ((w @ z0) - b * (w @ z_next)) / den
        s = (b * (w @ z0) - (w @ z_next)) / den
        p, q = o + t * z0, o_next + s * z_next
        d, a = t, (q - p) @ x1
        theta = np.arctan2(np.cross(x0, x1) @ z0, x0 @ x1)
        alpha = np.arctan2(np.cross(z0, z_next) @ x1, z0 @ z_next)
        beta = 0.0
    else:
        # Hayati: d = 0, the next origin where the next axis meets the plane
        # through o perpendicular to z0.
        den = z_next @ z0
        s = ((o - o_next) @ z0) / den
        q = o_next + s * z_next
        v = q - o
        a = np.linalg.norm(v)
        if a > 1e-9:
            x1 = v / a
            theta = np.arctan2(np.cross(x0, x1) @ z0, x0 @ x1)
        else:
            a, theta = 0.0, 0.0
        d = 0.0
        Rt = R @ _rz(theta)[:3, :3]
        wv = Rt.T @ z_next
        beta = np.arcsin(np.clip(wv[0], -1, 1))
        alpha = np.arctan2(-wv[1], wv[2])
    T = _mdh(theta, d, a, alpha, beta)
    return (theta, d, a, alpha, beta), F @ T


def model_from_urdf(path, tip: str, base: str | None = None, tool: str = "point",
                    name: str | None = None, parallel_deg: float = PARALLEL_DEG):
    """An exact MDH model of the URDF chain from `base` to `tip`.

    Parameters
    ----------
    path : str or Path
    tip, base : str
        Link names; `base` is the URDF root by default.
    tool : {"point", "frame"}
    name : str, optional
    parallel_deg : float, [deg]

    Returns
    -------
    model : RobotModel
        With every candidate parameter marked (see :func:`candidate_parameters`);
        :func:`symcal.analysis.selection.select_identified` narrows them.
    chain : UrdfChain
    """
    if tool not in ("point", "frame"):
        raise InputError(f"--tool must be 'point' or 'frame', got {tool!r}")
    ch = chain_from_urdf(path, tip, base)
    n = len(ch.joints)
    # Joint frames and axes at q = 0, in the base link.
    T = ch.origins[0].copy()
    axes_o, axes_z = [], []
    for i in range(n):
        axes_o.append(T[:3, 3].copy())
        axes_z.append(_unit(T[:3, :3] @ ch.axes[i]))
        T = T @ ch.origins[i + 1]
    T_tip = T
    # Frame 0: z along joint 1, origin the point of axis 1 closest to the base origin.
    z0 = axes_z[0]
    o0 = axes_o[0] - (axes_o[0] @ z0) * z0
    ref = np.array([1.0, 0, 0]) if abs(z0[0]) < 0.9 else np.array([0, 1.0, 0])
    x0 = _unit(ref - (ref @ z0) * z0)
    F = np.eye(4)
    F[:3, :3] = np.column_stack([x0, np.cross(z0, x0), z0])
    F[:3, 3] = o0
    base_T = F.copy()
    rows = []
    for i in range(n - 1):
        p, F = _mdh_step(F, axes_o[i + 1], axes_z[i + 1], parallel_deg)
        rows.append(p)
    if tool == "frame":
        p, F = _mdh_step(F, T_tip[:3, 3], T_tip[:3, 2], parallel_deg)
        rows.append(p)
        rel = np.linalg.inv(F) @ T_tip  # Rz(theta) Tz(d)
        rows.append((np.arctan2(rel[1, 0], rel[0, 0]), rel[2, 3], 0.0, 0.0, 0.0))
    else:
        v = F[:3, :3].T @ (T_tip[:3, 3] - F[:3, 3])  # tip in frame n-1
        rows.append((0.0, v[2], v[0], 0.0, 0.0))
        rows.append((np.pi / 2, 0.0, v[1], 0.0, 0.0))
    nominal = np.array(rows, dtype=float)
    nominal[:, [0, 3, 4]] = np.degrees(nominal[:, [0, 3, 4]])
    nominal = np.where(np.abs(nominal) < 1e-12, 0.0, nominal)
    stem = Path(path).name.removesuffix(".xacro").removesuffix(".urdf")
    model = RobotModel(name=name or f"{stem} ({ch.base} -> {ch.tip})",
                       nominal=nominal, limits=ch.limits, identified=(),
                       source=str(path), base=base_T, joint_types=ch.types)
    model = model.with_identified(candidate_parameters(model, tool))
    # A tool is the least known part of a cell (a ball screwed on by hand):
    # its offsets get wider bounds than the arm's.
    tool_offsets = [f"a{n}", f"a{n + 1}", f"d{n + 1}"] if tool == "point" else [f"d{n + 1}"]
    model = model.with_bounds({p: (-TOOL_BOUND_MM, TOOL_BOUND_MM) for p in tool_offsets
                               if p in model.identified})
    # The arm's deviations get a prior of the size of manufacturing tolerances;
    # the tool's offsets none.
    prior = {p: PRIOR_ANGLE_DEG if model.is_angle(p) else PRIOR_LENGTH_MM
             for p in model.identified if p not in tool_offsets}
    model = replace(model, prior=prior, tool_kind=tool)
    return replace(model, masses=urdf_masses(path, ch, model)), ch


def urdf_masses(path, ch, model) -> tuple:
    """The URDF's ``<inertial>`` masses as point masses in `model`'s MDH frames.

    Every link below the chain's base counts, with the body of the nearest
    link of the chain it hangs from (a hand and its fingers move with the
    last joint; a finger's own joint is taken at 0); the base's own links do
    not move and are left out. Returns ``((frame, kg, x, y, z [mm]), ...)``
    (:attr:`RobotModel.masses`), empty when the URDF has no inertials.
    """
    from ..kinematics.chain import params_to_internal
    from ._urdfxml import _origin

    robot = _load(path).robot
    parent_joint = {j.child: j for j in robot.joints}
    # the chain's links from the base to the tip, with their body (revolute joints passed)
    chain_links, link = [ch.tip], ch.tip
    while link != ch.base:
        link = parent_joint[link].parent
        chain_links.append(link)
    body, k = {}, 0
    for link in reversed(chain_links):
        if link != ch.base and parent_joint[link].type in MOVING:
            k += 1
        body[link] = k
    # world poses at q = 0 of every link below the base
    world = {ch.base: np.eye(4)}

    def pose(name):
        if name not in world:
            j = parent_joint.get(name)
            if j is None:
                return None
            up = pose(j.parent)
            world[name] = None if up is None else up @ _origin(j, path)
        return world[name]

    p = params_to_internal(model.nominal.reshape(-1), model.n_joints + 1).reshape(-1, 5)
    F = [np.asarray(model.base, float)]
    for row in p[:-1]:
        F.append(F[-1] @ _mdh(*row))
    out = []
    for lk in robot.links:
        inertial = getattr(lk, "inertial", None)
        if inertial is None or inertial.mass is None or not float(inertial.mass) > 0:
            continue
        a = lk.name
        while a not in body and a in parent_joint:
            a = parent_joint[a].parent
        W = pose(lk.name)
        if a not in body or body[a] == 0 or W is None:
            continue
        com = np.eye(4) if inertial.origin is None else np.array(inertial.origin, float)
        c_world = W @ np.append(com[:3, 3] * M_TO_MM, 1.0)
        x, y, z = (np.linalg.inv(F[body[a]]) @ c_world)[:3]
        out.append((body[a], float(inertial.mass), float(x), float(y), float(z)))
    return tuple(out)


def candidate_parameters(model: RobotModel, tool: str) -> list:
    """Every parameter that can matter for the tool kind, before the base-parameter choice.

    All five of every joint frame but the last; for the last joint frame and the
    tool, only what the tool kind can see: the Cartesian tip offset
    ``a_n, a_{n+1}, d_{n+1}`` for a point, or the last joint frame and the
    tool's ``theta, d`` for a frame. ``beta`` is a candidate only for
    (near-)parallel consecutive axes (elsewhere it is redundant), and ``d``
    only elsewhere, except a prismatic joint's ``d``: its zero offset
    (:func:`~symcal.kinematics.model.joint_offset_name`), always a candidate,
    as a revolute joint's ``theta`` is. Which of them the data see (a
    prismatic joint's axis direction; of its line's position, what the next
    joints' parameters do not absorb) is left to the numerical selection.
    """
    n = model.n_joints
    out = []
    for i in range(1, n):
        parallel = abs(model.nominal[i - 1, 3]) < PARALLEL_DEG or \
            abs(abs(model.nominal[i - 1, 3]) - 180) < PARALLEL_DEG
        for k in KINDS:
            if (k == "beta" and not parallel) or (k == "d" and parallel
                                                   and not model.is_prismatic(i)):
                continue
            out.append(f"{k}{i}")
    if tool == "point":
        out += [f"a{n}", f"a{n + 1}", f"d{n + 1}"]
    else:
        out += [f"{k}{n}" for k in ("theta", "d", "a", "alpha")] + [f"theta{n + 1}", f"d{n + 1}"]
    return out


def expanded_urdf(path) -> bytes:
    """The whole text of a URDF, or of a xacro's expansion (a plain URDF), checked as the
    import checks it (``symcal urdf expand``)."""
    from ._urdfsource import load_urdf_document

    return load_urdf_document(path).text


def urdf_fk(path, tip: str, q_deg, base: str | None = None) -> np.ndarray:
    """Tip frames [mm] from yourdfpy's own forward kinematics (an independent check).

    Parameters
    ----------
    q_deg : ndarray, shape (m, n), [deg; mm for a prismatic joint]
        The chain's joint values, base to tip.
    """
    ch = chain_from_urdf(path, tip, base)
    urdf = _load(path)
    out = []
    q_all = np.atleast_2d(np.asarray(q_deg, float))
    q_all = np.where(ch.prismatic, q_all / M_TO_MM, np.radians(q_all))  # yourdfpy: m, rad
    for q in q_all:
        cfg = dict(zip(ch.joints, q))
        urdf.update_cfg(cfg)
        T = np.array(urdf.get_transform(tip, ch.base), dtype=float)
        T[:3, 3] *= M_TO_MM
        out.append(T)
    return np.array(out)
