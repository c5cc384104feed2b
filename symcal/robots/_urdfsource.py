"""A URDF or xacro file read into its kinematics: what the import and the export parse.

Only ``<robot>``'s own ``<link>``, ``<joint>`` and ``<material>`` children
describe a robot. ``<transmission>``, ``<ros2_control>``, ``<gazebo>``,
``<mujoco>`` and every other extension are dropped before anything reads the
file, wherever they stand (a ``<joint name=...>`` inside a transmission is
not a joint), and so are the unknown children of a link or a joint. The
elements that remain keep their line in the user's file, so that an error
names the element and its line. A xacro file is expanded first
(:mod:`._xacro`); its lines are those of the expansion.

The tree must be one: every joint's parent and child a link of the file, no
link with two parents, exactly one root.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["UrdfSource", "urdf_source", "load_urdf_document"]

#: What yourdfpy reads of each element of the robot; everything else is dropped.
_KEEP = {"link": {"inertial", "visual", "collision"},
         "joint": {"origin", "parent", "child", "axis", "calibration", "dynamics", "limit",
                   "mimic", "safety_controller"},
         "material": None}
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_DOCS: dict = {}


@dataclass(frozen=True)
class UrdfSource:
    """A URDF file, or a xacro file with the arguments and package folders to expand it.

    Attributes
    ----------
    path : Path
    xacro_args : tuple of (str, str)
        ``(name, value)`` of ``--xacro-arg name:=value``.
    package_paths : tuple of (str, str)
        ``(name or "", folder)`` of ``--package-path [NAME=]DIR``.
    """

    path: Path
    xacro_args: tuple = ()
    package_paths: tuple = ()

    def __str__(self) -> str:
        return str(self.path)

    def __fspath__(self) -> str:
        return str(self.path)


def urdf_source(path, xacro_args=(), package_paths=()) -> UrdfSource:
    """A :class:`UrdfSource` from the command line's ``--xacro-arg`` and ``--package-path``.

    `path` may already be a :class:`UrdfSource` (returned unchanged when no
    argument is given).
    """
    from ._xacro import parse_package_paths, parse_xacro_args

    if isinstance(path, UrdfSource) and not xacro_args and not package_paths:
        return path
    return UrdfSource(Path(path), parse_xacro_args(xacro_args), parse_package_paths(package_paths))


@dataclass(frozen=True)
class UrdfDocument:
    """A source's text and its kinematic tree (extensions dropped, lines kept)."""

    source: UrdfSource
    text: bytes
    tree: object  # lxml root element, stripped
    expanded: bool

    def at(self, line) -> str:
        """``PATH, line N``: where an element stands (in the expansion of a xacro)."""
        if line is None:
            return str(self.source.path)
        if self.expanded:
            return f"{self.source.path}, line {line} of its xacro expansion"
        return f"{self.source.path}, line {line}"

    def joint_line(self, name: str):
        for j in self.tree.findall("joint"):
            if j.get("name") == name:
                return j.sourceline
        return None


def load_urdf_document(path) -> UrdfDocument:
    """Read, expand (a xacro), parse, strip and check a URDF; cached for one source."""
    from lxml import etree

    from .._io import read_input_bytes
    from ._xacro import expand_xacro, is_xacro

    src = urdf_source(path)
    text = read_input_bytes(src.path, "URDF file")
    expanded = is_xacro(src.path, text)
    if expanded:
        text = expand_xacro(src.path, src.xacro_args, src.package_paths)
    elif src.xacro_args:
        raise InputError(f"--xacro-arg given, but {src.path} is not a xacro file")
    key = (src, text)
    if key in _DOCS:
        return _DOCS[key]
    try:
        root = etree.fromstring(text)
    except etree.XMLSyntaxError as exc:
        line, col = exc.position if exc.position else (None, None)
        where = f", line {line}, column {col}" if line else ""
        msg = " ".join(str(exc.msg).split())[:150]
        raise InputError(f"{src.path}{where}: malformed XML ({msg})") from None
    except ValueError as exc:  # e.g. an encoding declaration in a str
        raise InputError(f"{src.path}: malformed XML ({' '.join(str(exc).split())[:150]})") from None
    doc = UrdfDocument(src, text, _strip(root), expanded)
    if doc.tree.tag != "robot":
        raise InputError(f"{doc.at(doc.tree.sourceline)}: the root element is <{doc.tree.tag}>, "
                         "not <robot> (is this a URDF?)")
    _check_numbers(doc)
    _check_tree(doc)
    _DOCS.clear()  # keep one: a CLI run reads one URDF several times
    _DOCS[key] = doc
    return doc


def _strip(root):
    """`root` without the elements that are not kinematics (each kept element keeps its
    source line)."""
    for el in list(root):
        keep = _KEEP.get(el.tag, False) if isinstance(el.tag, str) else False
        if keep is False:
            root.remove(el)
        elif keep is not None:
            for child in list(el):
                if not isinstance(child.tag, str) or child.tag not in keep:
                    el.remove(child)
    return root


def load_yourdfpy(doc: UrdfDocument):
    """The yourdfpy model of the stripped tree (its scene graph for an independent FK)."""
    from lxml import etree

    from .._interrupt import interrupt_recorded

    with interrupt_recorded():  # its import (trimesh's) swallows a Ctrl-C: stop here
        import yourdfpy

    try:
        return yourdfpy.URDF.load(io.BytesIO(etree.tostring(doc.tree)), load_meshes=False,
                                  build_scene_graph=True, build_collision_scene_graph=False,
                                  load_collision_meshes=False)
    except Exception as exc:  # noqa: BLE001 - yourdfpy raises many types on bad input
        first = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else ""
        raise InputError(f"{doc.source.path}: not a valid URDF ({type(exc).__name__}: "
                         f"{first})") from None


def _check_numbers(doc: UrdfDocument) -> None:
    """Every number yourdfpy will parse, checked first so that the error names the element,
    its joint or link, and the line."""
    for el in doc.tree.iter():
        if not isinstance(el.tag, str):
            continue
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
                raise InputError(f"{doc.at(el.sourceline)}: {who}<{el.tag} {attr}="
                                 f"\"{el.attrib[attr]}\">: not {n} number(s)") from None
            if len(vals) != n or not all(np.isfinite(vals)):
                raise InputError(f"{doc.at(el.sourceline)}: {who}<{el.tag} {attr}="
                                 f"\"{el.attrib[attr]}\">: expected {n} finite number(s)")


def _check_tree(doc: UrdfDocument) -> None:
    """One tree: named links, joints of known types between links of the file, one parent
    each, one root."""
    links = {}
    for lk in doc.tree.findall("link"):
        name = lk.get("name")
        if not name:
            raise InputError(f"{doc.at(lk.sourceline)}: a <link> without a name")
        if name in links:
            raise InputError(f"{doc.at(lk.sourceline)}: a second link {name!r} (the first is "
                             f"on line {links[name]})")
        links[name] = lk.sourceline
    if not links:
        raise InputError(f"{doc.source.path}: no <link> in <robot>" + (
            " (a xacro of macros only? import the file that calls them)" if doc.expanded else ""))
    parent_of, names = {}, set()
    for j in doc.tree.findall("joint"):
        name, kind, at = j.get("name"), j.get("type"), doc.at(j.sourceline)
        if not name:
            raise InputError(f"{at}: a <joint> without a name")
        if name in names:
            raise InputError(f"{at}: a second joint {name!r}")
        names.add(name)
        if kind not in JOINT_TYPES:
            raise InputError(f"{at}: joint {name!r}: unknown type {kind!r} (revolute, "
                             "continuous, prismatic, fixed, floating or planar)")
        ends = {}
        for end in ("parent", "child"):
            el = j.find(end)
            ends[end] = None if el is None else el.get("link")
            if ends[end] not in links:
                raise InputError(f"{at}: joint {name!r}: " + (
                    f"no <{end} link=...>" if ends[end] is None else
                    f"{end} link {ends[end]!r} is not a link of the file"))
        child = ends["child"]
        if child in parent_of:
            first, line, _ = parent_of[child]
            raise InputError(f"{at}: link {child!r} has two parents, joints {first!r} (line "
                             f"{line}) and {name!r}: a URDF is a tree, each link has one "
                             "parent joint")
        parent_of[child] = (name, j.sourceline, ends["parent"])
    roots = [n for n in links if n not in parent_of]
    if len(roots) > 1:
        shown = ", ".join(repr(r) for r in roots[:5]) + (", ..." if len(roots) > 5 else "")
        raise InputError(f"{doc.source.path}: {len(roots)} root links ({shown}), not one: a "
                         "URDF is one tree; join them with fixed joints, or import each "
                         "robot from its own file")
    children: dict = {}
    for child, (_, _, parent) in parent_of.items():
        children.setdefault(parent, []).append(child)
    seen, todo = set(roots), list(roots)
    while todo:
        for c in children.get(todo.pop(), ()):
            seen.add(c)
            todo.append(c)
    if len(seen) < len(links):
        lost = next(n for n in links if n not in seen)
        raise InputError(f"{doc.at(parent_of[lost][1])}: the joints form a loop (through link "
                         f"{lost!r}, joint {parent_of[lost][0]!r})")
