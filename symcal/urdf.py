"""URDF -> MDH model, exactly: the revolute chain between a base link and a tip link.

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
limits [-360, 360] deg. Prismatic, floating and planar joints, and mimic
joints on the chain, are refused.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .errors import InputError
from .model import KINDS, RobotModel

__all__ = ["UrdfChain", "chain_from_urdf", "model_from_urdf", "PARALLEL_DEG", "urdf_fk",
           "candidate_parameters", "select_identified", "synthetic_contact_campaign",
           "export_urdf", "urdf_from_model"]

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
M_TO_MM = 1000.0
_LOADED: dict = {}


@dataclass(frozen=True)
class UrdfChain:
    """The kinematic chain read from a URDF.

    Attributes
    ----------
    joints : list of str
        The revolute joints from base to tip.
    origins : ndarray, shape (n + 1, 4, 4), [mm]
        ``origins[i]``: the fixed transform from the child link of joint i
        (the base link for i = 0) to the next joint's frame, fixed joints
        folded in; ``origins[n]`` ends at the tip.
    axes : ndarray, shape (n, 3)
        Unit joint axes in their joint frames.
    limits : ndarray, shape (n, 2), [deg]
    base, tip : str
    source : str
    """

    joints: list
    origins: np.ndarray
    axes: np.ndarray
    limits: np.ndarray
    base: str
    tip: str
    source: str

    def fk(self, q_deg) -> np.ndarray:
        """Tip frames in the base link, shape (m, 4, 4), [mm].

        Plain numpy on the URDF's own origins and axes (Rodrigues' formula),
        independent of the MDH conversion: the check that ``urdf import``
        prints.
        """
        q = np.radians(np.atleast_2d(q_deg))
        T = np.broadcast_to(self.origins[0], (len(q), 4, 4)).copy()
        for i, (x, y, z) in enumerate(self.axes):
            c, s = np.cos(q[:, i]), np.sin(q[:, i])
            C = 1 - c
            R = np.zeros((len(q), 4, 4))
            R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = c + x * x * C, x * y * C - z * s, x * z * C + y * s
            R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = y * x * C + z * s, c + y * y * C, y * z * C - x * s
            R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = z * x * C - y * s, z * y * C + x * s, c + z * z * C
            R[:, 3, 3] = 1.0
            T = T @ R @ self.origins[i + 1]
        return T


def _load(path):
    """Parse a URDF with yourdfpy; every failure is an InputError naming the file."""
    import yourdfpy

    from lxml import etree

    from ._io import read_input_bytes

    path = Path(path)
    text = read_input_bytes(path, "URDF file")

    try:
        etree.fromstring(text)
    except etree.XMLSyntaxError as exc:
        line, col = exc.position if exc.position else (None, None)
        where = f", line {line}, column {col}" if line else ""
        msg = " ".join(str(exc.msg).split())[:150]
        raise InputError(f"{path}{where}: malformed XML ({msg})") from None
    except ValueError as exc:  # e.g. an encoding declaration in a str
        raise InputError(f"{path}: malformed XML ({' '.join(str(exc).split())[:150]})") from None
    key = (str(path.resolve()), text)
    if key in _LOADED:
        return _LOADED[key]
    _check_numbers(etree.fromstring(text), path)
    try:
        urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True,
                                  build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as exc:  # noqa: BLE001 - yourdfpy raises many types on bad input
        first = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else ""
        raise InputError(f"{path}: not a valid URDF ({type(exc).__name__}: {first})") from None
    _LOADED.clear()  # keep one: a CLI run reads one URDF several times
    _LOADED[key] = urdf
    return urdf


def _check_numbers(root, path) -> None:
    """Every number yourdfpy will parse, checked first so that the error names the element,
    its joint or link, and the line."""
    for el in root.iter():
        for attr, n in (("xyz", 3), ("rpy", 3), ("lower", 1), ("upper", 1), ("value", 1)):
            if attr not in el.attrib or (attr == "value" and el.tag not in ("mass",)):
                continue
            owner = el.getparent()
            while owner is not None and owner.tag not in ("joint", "link"):
                owner = owner.getparent()
            who = f"{owner.tag} {owner.get('name')!r}, " if owner is not None else ""
            parts = el.attrib[attr].split()
            try:
                vals = [float(v) for v in parts]
            except ValueError:
                raise InputError(f"{path}, line {el.sourceline}: {who}<{el.tag} {attr}="
                                 f"\"{el.attrib[attr]}\">: not {n} number(s)") from None
            if len(vals) != n or not all(np.isfinite(vals)):
                raise InputError(f"{path}, line {el.sourceline}: {who}<{el.tag} {attr}="
                                 f"\"{el.attrib[attr]}\">: expected {n} finite number(s)")
    for j in root.iter("joint"):
        kind = j.get("type")
        if kind not in ("revolute", "continuous", "prismatic", "fixed", "floating", "planar"):
            raise InputError(f"{path}, line {j.sourceline}: joint {j.get('name')!r}: unknown "
                             f"type {kind!r} (revolute, continuous, prismatic, fixed, floating "
                             "or planar)")


def _where(path, joint_name: str) -> str:
    """``PATH, line N`` of the joint `joint_name` (``PATH`` alone when it cannot be found)."""
    from lxml import etree

    try:
        root = etree.fromstring(Path(path).read_bytes())
    except (OSError, etree.XMLSyntaxError):
        return str(path)
    for j in root.iter("joint"):
        if j.get("name") == joint_name:
            return f"{path}, line {j.sourceline}"
    return str(path)


def _origin(joint, path) -> np.ndarray:
    T = np.eye(4) if joint.origin is None else np.array(joint.origin, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{path}: joint {joint.name!r}: malformed origin")
    T = T.copy()
    T[:3, 3] *= M_TO_MM
    return T


def chain_from_urdf(path, tip: str, base: str | None = None) -> UrdfChain:
    """The revolute chain from `base` (the URDF root by default) to the link `tip`.

    Raises
    ------
    InputError
        For a missing tip or base link, a base that is not an ancestor of the
        tip, or an unsupported joint (prismatic, floating, planar, mimic) on
        the chain.
    """
    urdf = _load(path)
    robot = urdf.robot
    links = [link.name for link in robot.links]
    if tip not in links:
        raise InputError(f"{path}: no link {tip!r} (links: {', '.join(links)})")
    parent_joint = {j.child: j for j in robot.joints}
    roots = [name for name in links if name not in parent_joint]
    base = base or (roots[0] if roots else links[0])
    if base not in links:
        raise InputError(f"{path}: no link {base!r} (links: {', '.join(links)})")
    path_joints = []
    link = tip
    while link != base:
        if link not in parent_joint:
            raise InputError(f"{path}: link {base!r} is not on the path from the root to {tip!r}")
        j = parent_joint[link]
        path_joints.append(j)
        link = j.parent
        if len(path_joints) > len(robot.joints):
            raise InputError(f"{path}: the joints form a loop")
    path_joints.reverse()
    origins, axes, limits, names = [np.eye(4)], [], [], []
    for j in path_joints:
        if j.mimic is not None:
            raise InputError(f"{_where(path, j.name)}: joint {j.name!r} mimics {j.mimic.joint!r}: mimic joints "
                             "on the chain are not supported")
        if j.type == "fixed":
            origins[-1] = origins[-1] @ _origin(j, path)
            continue
        if j.type not in ("revolute", "continuous"):
            raise InputError(f"{_where(path, j.name)}: joint {j.name!r} is {j.type}: symcal models revolute "
                             "chains only (prismatic, floating and planar joints are not supported)")
        origins[-1] = origins[-1] @ _origin(j, path)
        axis = np.array([0.0, 0.0, 1.0] if j.axis is None else j.axis, dtype=float)
        norm = np.linalg.norm(axis)
        if not np.isfinite(norm) or norm < 1e-12:
            raise InputError(f"{_where(path, j.name)}: joint {j.name!r}: zero or malformed axis")
        axes.append(axis / norm)
        if j.type == "continuous" or j.limit is None or j.limit.lower is None \
                or j.limit.upper is None:
            lim = (-360.0, 360.0)
        else:
            lim = (np.degrees(float(j.limit.lower)), np.degrees(float(j.limit.upper)))
            if not lim[0] < lim[1]:
                raise InputError(f"{path}: joint {j.name!r}: lower limit {lim[0]:g} deg is not "
                                 f"below the upper {lim[1]:g} deg")
        limits.append(lim)
        names.append(j.name)
        origins.append(np.eye(4))
    if not names:
        raise InputError(f"{path}: no revolute joint between {base!r} and {tip!r}")
    return UrdfChain(names, np.array(origins), np.array(axes), np.array(limits), base, tip,
                     str(path))


# -- MDH from axes ---------------------------------------------------------------------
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


def _rz(t):
    T = np.eye(4)
    T[:2, :2] = [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]]
    return T


def _mdh(theta, d, a, alpha, beta):
    ct, st, ca, sa, cb, sb = (np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha),
                              np.cos(beta), np.sin(beta))
    T = np.eye(4)
    T[:3, :3] = [[ct * cb - st * sa * sb, -st * ca, ct * sb + st * sa * cb],
                 [st * cb + ct * sa * sb, ct * ca, st * sb - ct * sa * cb],
                 [-ca * sb, sa, ca * cb]]
    T[:3, 3] = [a * ct, a * st, d]
    return T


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
        :func:`symcal.importers.identifiable.select_identified` narrows them.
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
    model = RobotModel(name=name or f"{Path(path).stem} ({ch.base} -> {ch.tip})",
                       nominal=nominal, limits=ch.limits, identified=(),
                       source=str(path), base=base_T)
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
    return replace(model, prior=prior, tool_kind=tool), ch


def candidate_parameters(model: RobotModel, tool: str) -> list:
    """Every parameter that can matter for the tool kind, before the base-parameter choice.

    All five of every joint frame but the last; for the last joint frame and the
    tool, only what the tool kind can see: the Cartesian tip offset
    ``a_n, a_{n+1}, d_{n+1}`` for a point, or the last joint frame and the
    tool's ``theta, d`` for a frame. ``beta`` is a candidate only for
    (near-)parallel consecutive axes (elsewhere it is redundant), and ``d``
    only elsewhere.
    """
    n = model.n_joints
    out = []
    for i in range(1, n):
        parallel = abs(model.nominal[i - 1, 3]) < PARALLEL_DEG or \
            abs(abs(model.nominal[i - 1, 3]) - 180) < PARALLEL_DEG
        for k in KINDS:
            if (k == "beta" and not parallel) or (k == "d" and parallel):
                continue
            out.append(f"{k}{i}")
    if tool == "point":
        out += [f"a{n}", f"a{n + 1}", f"d{n + 1}"]
    else:
        out += [f"{k}{n}" for k in ("theta", "d", "a", "alpha")] + [f"theta{n + 1}", f"d{n + 1}"]
    return out


def urdf_fk(path, tip: str, q_deg, base: str | None = None) -> np.ndarray:
    """Tip frames [mm] from yourdfpy's own forward kinematics (an independent check).

    Parameters
    ----------
    q_deg : ndarray, shape (m, n), [deg]
        Angles of the chain's revolute joints, base to tip.
    """
    ch = chain_from_urdf(path, tip, base)
    urdf = _load(path)
    out = []
    for q in np.radians(np.atleast_2d(q_deg)):
        cfg = dict(zip(ch.joints, q))
        urdf.update_cfg(cfg)
        T = np.array(urdf.get_transform(tip, ch.base), dtype=float)
        T[:3, 3] *= M_TO_MM
        out.append(T)
    return np.array(out)


# The base-parameter choice and the export live in their own modules; they are
# re-exported here so that ``symcal.urdf`` stays the one place to import from.
from .urdf_export import export_urdf, urdf_from_model  # noqa: E402
from .urdf_select import select_identified, synthetic_contact_campaign  # noqa: E402
