"""xacro files expanded into URDF text, with ROS packages found without ROS.

The expansion is the ``xacro`` package's own (the one ROS runs). What it
needs from ROS, the folder of a package (``$(find pkg)``, ``package://pkg``),
is found here instead, in this order:

1. ``--package-path NAME=DIR``: the package NAME is the folder DIR;
2. every ``--package-path DIR`` and every folder of ``ROS_PACKAGE_PATH``,
   searched below it (a few levels) for a folder with a ``package.xml`` whose
   ``<name>`` is the package, else a folder of that name;
3. ``AMENT_PREFIX_PATH``'s ``share/NAME`` (an installed ROS 2 package);
4. beside the file: each folder above it, and the folders in it.

A ``$(find pkg)`` that is not found expands to ``package://pkg``, which is
harmless where only a mesh's file name holds it (the kinematics need no
mesh), and an error, naming the package and how to point at it, where the
expansion has to read the file (an include, a YAML file).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path

from ..errors import InputError

__all__ = ["expand_xacro", "is_xacro", "parse_xacro_args", "parse_package_paths"]

#: How deep below a --package-path or ROS_PACKAGE_PATH folder a package is looked for.
SEARCH_DEPTH = 4
#: How many folders above the file are searched for a package beside it.
UP_LEVELS = 6
_CACHE: dict = {}
_NAME_RE = re.compile(rb"<name>\s*([^<\s]+)\s*</name>")


def is_xacro(path, text: bytes) -> bool:
    """A file to expand: named ``*.xacro``, or with an element of the xacro namespace or a
    link's or joint's attribute holding ``${...}`` or ``$(...)`` (not a comment: a URDF
    that xacro wrote keeps the xacro source's comments)."""
    if str(path).endswith(".xacro"):
        return True
    if b"${" not in text and b"$(" not in text and b"xacro" not in text:
        return False
    from lxml import etree

    try:
        root = etree.fromstring(text)
    except (etree.XMLSyntaxError, ValueError):
        return False  # the import's own parse names the error
    for el in root.iter():
        if isinstance(el.tag, str) and "xacro" in (etree.QName(el).namespace or ""):
            return True
    # ${...} in the kinematics (not in a gazebo plugin's attribute, which xacro never saw)
    kinematic = [e for e in root if e.tag in ("link", "joint", "material")]
    values = list(root.attrib.values()) + [v for k in kinematic for el in k.iter()
                                           if isinstance(el.tag, str) for v in el.attrib.values()]
    return any("${" in v or "$(" in v for v in values)


def parse_xacro_args(items) -> tuple:
    """``["name:=value", ...]`` (``--xacro-arg``) as ``(("name", "value"), ...)``."""
    out = []
    for item in items or ():
        name, sep, value = str(item).partition(":=")
        if not sep or not name.strip():
            raise InputError(f"--xacro-arg {item!r}: expected NAME:=VALUE (as in ROS: "
                             "use_gripper:=false)")
        out.append((name.strip(), value))
    return tuple(out)


def parse_package_paths(items) -> tuple:
    """``--package-path`` values, each ``DIR`` or ``NAME=DIR``, checked to be folders."""
    out = []
    for item in items or ():
        name, sep, folder = str(item).rpartition("=")
        if not sep or os.sep in name or not name:
            name, folder = "", str(item)
        if not Path(folder).is_dir():
            raise InputError(f"--package-path {item!r}: {folder} is not a folder")
        out.append((name, str(Path(folder).resolve())))
    return tuple(out)


def _package_name(folder: Path) -> str | None:
    try:
        m = _NAME_RE.search((folder / "package.xml").read_bytes())
    except OSError:
        return None
    return m.group(1).decode() if m else None


def _crawl(root: Path, pkg: str):
    """The folder below `root` (breadth first) whose package.xml names `pkg`, else the
    first folder called `pkg`."""
    by_name, level = None, [root]
    for _ in range(SEARCH_DEPTH + 1):
        nxt = []
        for d in level:
            if _package_name(d) == pkg:
                return d
            if by_name is None and d.name == pkg:
                by_name = d
            try:
                nxt += sorted(c for c in d.iterdir() if c.is_dir() and not c.name.startswith("."))
            except OSError:
                pass
        level = nxt
    return by_name


class _Finder:
    """Package name -> folder, by the rules of the module docstring."""

    def __init__(self, file: Path, package_paths: tuple):
        self.file = file
        self.named = {n: Path(d) for n, d in package_paths if n}
        self.roots = [Path(d) for n, d in package_paths if not n]
        self.roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)
                       if p and Path(p).is_dir()]
        self.prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
                         if p]
        self.memo: dict = {}

    def __call__(self, pkg: str) -> Path | None:
        if pkg not in self.memo:
            self.memo[pkg] = self._find(pkg)
        return self.memo[pkg]

    def _find(self, pkg):
        if pkg in self.named:
            return self.named[pkg]
        for root in self.roots:
            hit = _crawl(root, pkg)
            if hit is not None:
                return hit
        for prefix in self.prefixes:
            if (prefix / "share" / pkg).is_dir():
                return prefix / "share" / pkg
        up = self.file.resolve().parent
        for _ in range(UP_LEVELS):
            if _package_name(up) == pkg or up.name == pkg:
                return up
            try:
                children = sorted(c for c in up.iterdir() if c.is_dir())
            except OSError:
                children = []
            for c in children:
                if _package_name(c) == pkg:
                    return c
            if (up / pkg).is_dir():
                return up / pkg
            if up.parent == up:
                break
            up = up.parent
        return None

    def not_found(self, pkg: str, needed_for: str, by: str) -> InputError:
        return InputError(
            f"{by}: ROS package {pkg!r} not found (needed for {needed_for}): point at its "
            f"folder with --package-path {pkg}=DIR, or --package-path DIR of a folder that "
            "holds it (a folder with a package.xml naming it, or of that name), or set "
            "ROS_PACKAGE_PATH")


@contextlib.contextmanager
def _ros_free_xacro(finder: _Finder):
    """xacro with $(find) and package:// resolved by `finder` (and stderr captured)."""
    import xacro
    import xacro.substitution_args as sa

    old = sa._eval_find, sa._eval_dict["find"], xacro.abs_filename_spec

    def find(pkg):
        hit = finder(pkg)
        return str(hit) if hit is not None else f"package://{pkg}"

    def abs_filename_spec(spec):
        if spec.startswith("package://"):
            pkg, _, rest = spec[len("package://"):].partition("/")
            hit = finder(pkg)
            if hit is None:
                by = xacro.filestack[-1] if xacro.filestack and xacro.filestack[-1] else finder.file
                raise finder.not_found(pkg, f"{pkg}/{rest}", by)
            return str(hit / rest)
        return old[2](spec)

    sa._eval_find, sa._eval_dict["find"], xacro.abs_filename_spec = find, find, abs_filename_spec
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            yield xacro
    finally:
        sa._eval_find, sa._eval_dict["find"], xacro.abs_filename_spec = old


def _declared_args(files) -> set:
    """The names of every ``<xacro:arg>`` and every ``$(arg NAME)`` in the xacro `files`."""
    from lxml import etree

    out = set()
    for f in files:
        try:
            text = Path(f).read_bytes()
            root = etree.fromstring(text)
        except (OSError, etree.XMLSyntaxError, ValueError):
            continue
        out |= {m.decode() for m in re.findall(rb"\$\(arg\s+([^)\s]+)\s*\)", text)}
        for el in root.iter():
            if isinstance(el.tag, str) and el.tag.endswith("}arg") and "xacro" in el.tag:
                out.add(el.get("name"))
    return out


def _mtimes(files) -> tuple:
    out = []
    for f in files:
        try:
            out.append(os.stat(f).st_mtime_ns)
        except OSError:
            out.append(None)
    return tuple(out)


def expand_xacro(path, xacro_args: tuple = (), package_paths: tuple = ()) -> bytes:
    """The URDF text that ``xacro`` makes of `path`.

    Parameters
    ----------
    path : str or Path
    xacro_args : tuple of (str, str)
        ``(name, value)`` for ``$(arg name)`` (:func:`parse_xacro_args`).
    package_paths : tuple of (str, str)
        ``(name or "", folder)`` (:func:`parse_package_paths`).

    Raises
    ------
    InputError
        One line: a package that cannot be found, an argument that is not set or
        that the file does not declare, or xacro's own error with its file.
    """
    path = Path(path)
    env = (os.environ.get("ROS_PACKAGE_PATH", ""), os.environ.get("AMENT_PREFIX_PATH", ""))
    key = (str(path.resolve()), tuple(xacro_args), tuple(package_paths), env)
    hit = _CACHE.get(key)
    if hit is not None and _mtimes(hit[1]) == hit[2]:
        return hit[0]
    finder = _Finder(path, tuple(package_paths))
    with _ros_free_xacro(finder) as xacro:
        try:
            doc = xacro.process_file(str(path), mappings=dict(xacro_args))
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001 - xacro raises many kinds on bad input
            raise _xacro_error(xacro, path, exc) from None
        includes = [str(path)] + [str(f) for f in dict.fromkeys(xacro.all_includes)]
    declared = _declared_args(includes)
    unknown = [n for n, _ in xacro_args if n not in declared]
    if unknown:
        known = ", ".join(sorted(d for d in declared if d)) or "none"
        raise InputError(f"--xacro-arg {unknown[0]}: {path} has no <xacro:arg "
                         f"name=\"{unknown[0]}\"> nor $(arg {unknown[0]}) (its arguments: "
                         f"{known})")
    text = doc.toprettyxml(indent="  ", encoding="utf-8")
    _CACHE[key] = (text, includes, _mtimes(includes))
    return text


def _xacro_error(xacro, path, exc) -> InputError:
    """xacro's exception as one line naming the file it was reading."""
    import xml.parsers.expat

    from xacro.substitution_args import ArgException

    where = xacro.filestack[-1] if xacro.filestack and xacro.filestack[-1] else path
    inner = getattr(exc, "exc", None) or exc
    if isinstance(inner, ArgException):
        return InputError(f"{where}: xacro argument {str(inner)!r} is not set: give "
                          f"--xacro-arg {inner}:=VALUE")
    if isinstance(inner, OSError) and getattr(inner, "filename", None):
        return InputError(f"{where}: xacro cannot read {inner.filename} ({inner.strerror})")
    if isinstance(exc, xml.parsers.expat.ExpatError):
        return InputError(f"{where}, line {exc.lineno}, column {exc.offset}: malformed XML "
                          f"({xml.parsers.expat.ErrorString(exc.code)})")
    msg = " ".join(str(exc).split()) or type(exc).__name__
    old = [f for f in [path, *xacro.all_includes] if _old_syntax(f)]
    hint = (f"; {Path(old[0]).name} uses <property> or <macro> without the xacro: prefix, "
            "which xacro 2 no longer reads: write <xacro:property>, <xacro:macro>") if old else ""
    return InputError(f"{where}: xacro cannot expand it ({msg[:200]}){hint}")


def _old_syntax(file) -> bool:
    """A file of the first xacro syntax: ``<property>`` or ``<macro>`` without a prefix."""
    try:
        text = Path(file).read_bytes()
    except OSError:
        return False
    return re.search(rb"<(property|macro)\s", text) is not None
