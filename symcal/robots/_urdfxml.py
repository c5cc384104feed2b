"""Reading a URDF's chain of revolute and prismatic joints: the layer under ``urdf``
(import) and ``urdf_export``.

Parsing (yourdfpy, with every number checked first so that an error names the
element, its joint and the line), the chain from a base link to a tip link
with its fixed origins and axes, and the MDH transform both directions share.
Neither the import nor the export is imported here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._urdfsource import UrdfSource, load_urdf_document, load_yourdfpy, urdf_source

__all__ = ["M_TO_MM", "UrdfChain", "chain_from_urdf", "UrdfSource", "urdf_source"]

M_TO_MM = 1000.0
#: The longest chain of an arm read as metres [mm]: the links' offsets from the first
#: joint to the tip added up. The longest-reach industrial arms reach under 5 m and their
#: offsets add up to less than twice that; an arm written in mm instead reads 1000 times
#: too long, so that even a 2 cm one passes this.
MAX_CHAIN_MM = 20000.0
#: A revolute joint whose limits span more than this [deg] (four turns: no arm's joint
#: travels as far, multi-turn wrists included, where a URDF has them at all) has limits in
#: degrees, read as radians.
MAX_TRAVEL_DEG = 4 * 360.0
#: A limit this large (in the URDF's radians or metres; public files write +-999999) says
#: "no limit": a revolute joint then gets a continuous one's +-360 deg, and neither check
#: of the limits' units applies (a slip in degrees or mm stays far below it).
UNLIMITED = 1e5
#: The joint types a chain may move by (a continuous joint is a revolute one).
MOVING = ("revolute", "continuous", "prismatic")
_LOADED: dict = {}


@dataclass(frozen=True)
class UrdfChain:
    """The kinematic chain read from a URDF.

    Attributes
    ----------
    joints : list of str
        The moving joints (revolute, continuous, prismatic) from base to tip.
    origins : ndarray, shape (n + 1, 4, 4), [mm]
        ``origins[i]``: the fixed transform from the child link of joint i
        (the base link for i = 0) to the next joint's frame, fixed joints
        folded in; ``origins[n]`` ends at the tip.
    axes : ndarray, shape (n, 3)
        Unit joint axes in their joint frames.
    limits : ndarray, shape (n, 2), [deg; mm for a prismatic joint]
    base, tip : str
    source : str
    types : tuple of str
        ``"revolute"`` or ``"prismatic"`` per joint (a continuous joint is revolute).
    """

    joints: list
    origins: np.ndarray
    axes: np.ndarray
    limits: np.ndarray
    base: str
    tip: str
    source: str
    types: tuple = ()

    @property
    def prismatic(self) -> np.ndarray:
        """Which joints are prismatic, shape (n,) of bool."""
        return np.array([t == "prismatic" for t in self.types] or [False] * len(self.joints))

    def fk(self, q_deg) -> np.ndarray:
        """Tip frames in the base link, shape (m, 4, 4), [mm].

        Plain numpy on the URDF's own origins and axes (Rodrigues' formula; a
        prismatic joint's value [mm] along its axis), independent of the MDH
        conversion: the check that ``urdf import`` prints. `q_deg` is in the
        file units: degrees, mm for a prismatic joint.
        """
        q_file = np.atleast_2d(np.asarray(q_deg, float))
        q = np.radians(q_file)
        T = np.broadcast_to(self.origins[0], (len(q), 4, 4)).copy()
        prismatic = self.prismatic
        for i, (x, y, z) in enumerate(self.axes):
            if prismatic[i]:
                P = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
                P[:, :3, 3] = q_file[:, i, None] * np.array([x, y, z])
                T = T @ P @ self.origins[i + 1]
                continue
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
    """The yourdfpy model of a URDF or xacro (a path or a :class:`UrdfSource`), its
    extensions dropped and every number and the tree checked first; cached for one source."""
    doc = load_urdf_document(path)
    key = (doc.source, doc.text)
    if key not in _LOADED:
        urdf = load_yourdfpy(doc)
        _LOADED.clear()  # keep one: a CLI run reads one URDF several times
        _LOADED[key] = urdf
    return _LOADED[key]


def _where(path, joint_name: str) -> str:
    """``PATH, line N`` of the joint `joint_name` (``PATH`` alone when it cannot be found)."""
    doc = load_urdf_document(path)
    return doc.at(doc.joint_line(joint_name))


def _origin(joint, path) -> np.ndarray:
    T = np.eye(4) if joint.origin is None else np.array(joint.origin, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{path}: joint {joint.name!r}: malformed origin")
    T = T.copy()
    T[:3, 3] *= M_TO_MM
    return T


def chain_from_urdf(path, tip: str, base: str | None = None) -> UrdfChain:
    """The chain of revolute and prismatic joints from `base` (the URDF root by default)
    to the link `tip`.

    A prismatic joint's limits are read in metres and kept in mm (a
    revolute joint's in radians, kept in degrees).

    Raises
    ------
    InputError
        For a missing tip or base link, a base that is not an ancestor of the
        tip, or an unsupported joint (floating, planar, mimic) on the chain.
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
    origins, axes, limits, names, types = [np.eye(4)], [], [], [], []
    for j in path_joints:
        if j.mimic is not None and j.type != "fixed":  # a fixed joint's mimic moves nothing
            raise InputError(f"{_where(path, j.name)}: joint {j.name!r} mimics "
                             f"{j.mimic.joint!r}: a mimic joint on the chain {base} -> {tip} is "
                             "not supported (choose a --tip before it)")
        if j.type == "fixed":
            origins[-1] = origins[-1] @ _origin(j, path)
            continue
        if j.type not in MOVING:
            raise InputError(f"{_where(path, j.name)}: joint {j.name!r} is {j.type}: symcal "
                             f"models revolute and prismatic joints only, and {j.name!r} is on "
                             f"the chain {base} -> {tip} (choose a --base after it or a --tip "
                             "before it)")
        origins[-1] = origins[-1] @ _origin(j, path)
        axis = np.array([0.0, 0.0, 1.0] if j.axis is None else j.axis, dtype=float)
        norm = np.linalg.norm(axis)
        if not np.isfinite(norm) or norm < 1e-12:
            raise InputError(f"{_where(path, j.name)}: joint {j.name!r}: zero or malformed "
                             "axis")
        axes.append(axis / norm)
        limits.append(_limits(j, path))
        names.append(j.name)
        types.append("prismatic" if j.type == "prismatic" else "revolute")
        origins.append(np.eye(4))
    if not names:
        raise InputError(f"{path}: no revolute or prismatic joint between {base!r} and {tip!r}")
    length = float(sum(np.linalg.norm(T[:3, 3]) for T in origins[1:]))
    if length > MAX_CHAIN_MM:
        raise InputError(f"{path}: the chain {base} -> {tip} is {length / M_TO_MM:.4g} m long "
                         f"(its offsets from {names[0]!r} on, added up), longer than any arm "
                         f"({MAX_CHAIN_MM / M_TO_MM:g} m): its lengths look like mm, but a "
                         "URDF's are metres (divide every xyz by 1000)")
    return UrdfChain(names, np.array(origins), np.array(axes), np.array(limits), base, tip,
                     str(path), tuple(types))


def _limits(j, path) -> tuple:
    """A joint's limits in file units: [deg] (a continuous joint's, or a revolute one's
    without them, +-360), [mm] for a prismatic joint (which must have them: its travel is
    what the URDF gives, and there is no default length)."""
    lim = None if j.limit is None else (j.limit.lower, j.limit.upper)
    unlimited = lim is not None and any(v is not None and abs(float(v)) >= UNLIMITED
                                        for v in lim)
    if j.type == "prismatic":
        if lim is None or lim[0] is None or lim[1] is None:
            raise InputError(f"{_where(path, j.name)}: prismatic joint {j.name!r} has no "
                             "<limit lower=... upper=...> (its travel, in metres)")
        lim, unit = (float(lim[0]) * M_TO_MM, float(lim[1]) * M_TO_MM), "mm"
    elif (j.type == "continuous" or lim is None or lim[0] is None or lim[1] is None
          or unlimited):
        return (-360.0, 360.0)
    else:
        lim, unit = (np.degrees(float(lim[0])), np.degrees(float(lim[1]))), "deg"
    if not lim[0] < lim[1]:
        raise InputError(f"{_where(path, j.name)}: joint {j.name!r}: lower limit {lim[0]:g} "
                         f"{unit} is not below the upper {lim[1]:g} {unit}")
    if unit == "deg" and lim[1] - lim[0] > MAX_TRAVEL_DEG:
        raise InputError(f"{_where(path, j.name)}: joint {j.name!r}: limits "
                         f"{float(j.limit.lower):g} to {float(j.limit.upper):g} rad are "
                         f"{(lim[1] - lim[0]) / 360:.0f} turns: they look like degrees, but a "
                         "URDF's angles are radians (multiply by pi/180)")
    if unit == "mm" and lim[1] - lim[0] > MAX_CHAIN_MM and not unlimited:
        raise InputError(f"{_where(path, j.name)}: prismatic joint {j.name!r}: limits "
                         f"{float(j.limit.lower):g} to {float(j.limit.upper):g} m, a travel of "
                         f"{(lim[1] - lim[0]) / M_TO_MM:.4g} m, longer than any axis "
                         f"({MAX_CHAIN_MM / M_TO_MM:g} m): they look like mm, but a URDF's "
                         "lengths are metres (divide by 1000)")
    return lim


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


