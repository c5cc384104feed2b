"""Reading a URDF's revolute chain: the layer under ``urdf`` (import) and ``urdf_export``.

Parsing (yourdfpy, with every number checked first so that an error names the
element, its joint and the line), the chain from a base link to a tip link
with its fixed origins and axes, and the MDH transform both directions share.
Neither the import nor the export is imported here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["M_TO_MM", "UrdfChain", "chain_from_urdf"]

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

    from .._io import read_input_bytes, staged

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
        urdf = yourdfpy.URDF.load(str(staged(path)), load_meshes=False, build_scene_graph=True,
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

    from .._io import staged

    try:
        root = etree.fromstring(staged(path).read_bytes())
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


