"""Model files: a :class:`RobotModel` from TOML (or a dict) and back (bounds files:
:mod:`symcal.kinematics.bounds_toml`).

Every error names the file and the key (``link[2].theta``, ``bounds.length``).
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..errors import ModelError
from ..models import MODELS_DIR
from .frames import rotation_from_rpy
from .model import (COMPLIANCE_PRIOR_DEG_PER_NM, HARMONIC_PRIOR_DEG, JOINT_TYPES, KINDS,
                    MAX_HARMONIC, TOOL_KINDS, RobotModel, builtin_model_path, compliance_names,
                    harmonic_names, parse_term, term_problem)

__all__ = ["model_from_toml", "model_from_dict", "model_to_toml", "load_model",
           "builtin_models"]


_LINK_KEYS = {"theta", "d", "a", "alpha", "beta", "limits", "identify", "type"}


_TOOL_KEYS = {"theta", "d", "a", "alpha", "beta", "identify", "kind"}


_TOP_KEYS = {"name", "units", "base", "link", "tool", "bounds", "prior", "nongeometric", "mass"}


# -- loading ---------------------------------------------------------------------
def _number(value, file, key) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f"expected a number, got {type(value).__name__} {value!r}", file, key)
    if not math.isfinite(value):
        raise ModelError(f"expected a finite number, got {value!r}", file, key)
    return float(value)


def _check_keys(table, allowed, file, where):
    if not isinstance(table, dict):
        raise ModelError(f"expected a table, got {type(table).__name__}", file, where)
    for k in table:
        if k not in allowed:
            raise ModelError(f"unknown key (allowed: {', '.join(sorted(allowed))})",
                             file, f"{where}.{k}" if where else k)


def _frame(table, keys, file, where):
    _check_keys(table, keys, file, where)
    values = []
    for k in KINDS:
        if k not in table:
            raise ModelError("missing key", file, f"{where}.{k}")
        values.append(_number(table[k], file, f"{where}.{k}"))
    ident = table.get("identify", [])
    if not isinstance(ident, list) or not all(isinstance(s, str) for s in ident):
        raise ModelError("expected a list of parameter kinds such as [\"a\", \"alpha\"]",
                         file, f"{where}.identify")
    for s in ident:
        if s not in KINDS:
            raise ModelError(f"unknown parameter kind {s!r} (allowed: {', '.join(KINDS)})",
                             file, f"{where}.identify")
    if len(set(ident)) != len(ident):
        raise ModelError("a parameter kind is listed twice", file, f"{where}.identify")
    return values, ident


def _base_from_table(table, file) -> np.ndarray:
    T = np.eye(4)
    if table is None:
        return T
    _check_keys(table, {"xyz", "rpy", "matrix"}, file, "base")
    if "matrix" in table:
        M = table["matrix"]
        if not (isinstance(M, list) and len(M) == 4 and all(isinstance(r, list) and len(r) == 4
                                                            for r in M)):
            raise ModelError("expected a 4x4 list of rows", file, "base.matrix")
        T = np.array([[_number(v, file, "base.matrix") for v in r] for r in M])
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0 \
                or not np.allclose(T[3], [0, 0, 0, 1]):
            raise ModelError("not a rigid transform (rotation part not orthonormal, or last "
                             "row not 0 0 0 1)", file, "base.matrix")
        return T
    for key in ("xyz", "rpy"):
        v = table.get(key, [0.0, 0.0, 0.0])
        if not isinstance(v, list) or len(v) != 3:
            raise ModelError("expected three numbers", file, f"base.{key}")
        table_v = [_number(x, file, f"base.{key}") for x in v]
        if key == "xyz":
            T[:3, 3] = table_v
        else:
            T[:3, :3] = rotation_from_rpy(np.radians(table_v))
    return T


def model_from_dict(data: dict, source: str = "<dict>") -> RobotModel:
    """Build a :class:`RobotModel` from the parsed TOML structure, checking every key."""
    file = source
    _check_keys(data, _TOP_KEYS, file, "")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ModelError("expected a string", file, "name")
    units = data.get("units", {"length": "mm", "angle": "deg"})
    _check_keys(units, {"length", "angle"}, file, "units")
    if units.get("length", "mm") != "mm" or units.get("angle", "deg") != "deg":
        raise ModelError("symcal models are in mm and deg", file, "units")
    base = _base_from_table(data.get("base"), file)
    links = data.get("link")
    if not isinstance(links, list) or not links:
        raise ModelError("expected at least one [[link]] table", file, "link")
    rows, limits, identified, types = [], [], [], []
    for i, link in enumerate(links, start=1):
        where = f"link[{i}]"
        values, ident = _frame(link, _LINK_KEYS, file, where)
        types.append(link.get("type", "revolute"))
        if types[-1] not in JOINT_TYPES:
            raise ModelError(f"expected one of {', '.join(JOINT_TYPES)}, got {types[-1]!r}", file,
                             f"{where}.type")
        lim = link.get("limits")
        if lim is None:
            raise ModelError("missing key", file, f"{where}.limits")
        if not isinstance(lim, list) or len(lim) != 2:
            raise ModelError("expected [lower, upper] in degrees", file, f"{where}.limits")
        lo, hi = (_number(v, file, f"{where}.limits") for v in lim)
        if not lo < hi:
            raise ModelError(f"lower limit {lo} is not below upper limit {hi}", file,
                             f"{where}.limits")
        rows.append(values)
        limits.append((lo, hi))
        identified += [f"{k}{i}" for k in ident]
    if "tool" not in data:
        raise ModelError("missing [tool] table", file, "tool")
    values, ident = _frame(data["tool"], _TOOL_KEYS, file, "tool")
    tool_kind = data["tool"].get("kind", "frame")
    if tool_kind not in TOOL_KINDS:
        raise ModelError(f"expected one of {', '.join(TOOL_KINDS)}, got {tool_kind!r}", file,
                         "tool.kind")
    rows.append(values)
    n = len(links)
    identified += [f"{k}{n + 1}" for k in ident]
    bounds = data.get("bounds", {})
    _check_keys(bounds, {"length", "angle", "parameter"}, file, "bounds")
    default = (_number(bounds.get("length", 5.0), file, "bounds.length"),
               _number(bounds.get("angle", 2.0), file, "bounds.angle"))
    for w, key, low, slip in zip(default, ("bounds.length", "bounds.angle"), MIN_HALF_WIDTH,
                                 ("metres? symcal reads mm", "radians? symcal reads degrees")):
        if w <= 0:
            raise ModelError("expected a positive half-width", file, key)
        if w < low:
            raise ModelError(f"a half-width of {w:g} holds every parameter tighter than any "
                             f"arm is made ({low:g}): {slip}", file, key)
    model = RobotModel(name=name, nominal=np.array(rows), limits=np.array(limits),
                       identified=(), default_bounds=default, source=source, base=base,
                       joint_types=tuple(types))
    model = model.with_identified(identified)
    overrides = {}
    per = bounds.get("parameter", {})
    if not isinstance(per, dict):
        raise ModelError("expected a table {name = [lower, upper]}", file, "bounds.parameter")
    prior, measured = _prior_from_table(data.get("prior"), model, file)
    for pname, pair in per.items():
        key = f"bounds.parameter.{pname}"
        if pname not in model.identified:
            raise ModelError("not an identified parameter of this model", file, key)
        if not isinstance(pair, list) or len(pair) != 2:
            raise ModelError("expected [lower, upper]", file, key)
        lo, hi = (_number(v, file, key) for v in pair)
        if not lo <= 0.0 <= hi or lo == hi:
            raise ModelError(f"bounds [{lo}, {hi}] must enclose 0 (the nominal value)", file, key)
        overrides[pname] = (lo, hi)
    model = replace(model, bound_overrides=overrides, prior=prior, tool_kind=tool_kind,
                    prior_measured=measured,
                    masses=_masses_from_tables(data.get("mass"), n, file))
    return _nongeometric_from_table(data.get("nongeometric"), model, file)


#: Narrowest [bounds] half-widths [mm, deg]: links are machined to ~0.05 mm, joint zeros
#: mastered to 0.01-0.1 deg; narrower is metres (3 mm: 0.003) or radians (0.5 deg: 0.0087).
MIN_HALF_WIDTH = (0.01, 0.05)


def _masses_from_tables(tables, n, file) -> tuple:
    """``[[mass]]``: ``frame`` (1..n, the body joint ``frame`` moves), ``kg``, ``xyz`` [mm]
    in that MDH frame: the gravity torques of the compliance terms."""
    if tables is None:
        return ()
    if not isinstance(tables, list):
        raise ModelError("expected [[mass]] tables", file, "mass")
    out = []
    for i, t in enumerate(tables, start=1):
        where = f"mass[{i}]"
        if not isinstance(t, dict):
            raise ModelError("expected a table", file, where)
        _check_keys(t, {"frame", "kg", "xyz"}, file, where)
        for key in ("frame", "kg", "xyz"):
            if key not in t:
                raise ModelError("missing key", file, f"{where}.{key}")
        frame = t["frame"]
        if isinstance(frame, bool) or not isinstance(frame, int) or not 1 <= frame <= n:
            raise ModelError(f"expected a frame number 1..{n}", file, f"{where}.frame")
        kg = _number(t["kg"], file, f"{where}.kg")
        if not kg > 0:
            raise ModelError("expected a positive mass [kg]", file, f"{where}.kg")
        xyz = t["xyz"]
        if not isinstance(xyz, list) or len(xyz) != 3:
            raise ModelError("expected [x, y, z] in mm", file, f"{where}.xyz")
        out.append((frame, kg, *(_number(v, file, f"{where}.xyz") for v in xyz)))
    return tuple(out)


def _nongeometric_from_table(table, model, file) -> RobotModel:
    """``[nongeometric]``: ``harmonics`` (order), ``compliance`` (true/false), ``joints``,
    ``prior`` [deg] and ``prior_compliance`` [deg/(N m)], and ``values`` (``name = value``,
    a calibrated model's terms). Every term is identified."""
    if table is None:
        return model
    _check_keys(table, {"harmonics", "compliance", "joints", "prior", "prior_compliance",
                        "values"}, file, "nongeometric")
    n = model.n_joints
    order = table.get("harmonics", 0)
    if isinstance(order, bool) or not isinstance(order, int) or not 0 <= order <= MAX_HARMONIC:
        raise ModelError(f"expected a harmonic order 0..{MAX_HARMONIC}", file,
                         "nongeometric.harmonics")
    compliance = table.get("compliance", False)
    if not isinstance(compliance, bool):
        raise ModelError("expected true or false", file, "nongeometric.compliance")
    joints = table.get("joints", list(range(1, n + 1)))
    if not isinstance(joints, list) or not all(isinstance(j, int) and not isinstance(j, bool)
                                               for j in joints):
        raise ModelError("expected a list of joint numbers", file, "nongeometric.joints")
    for j in joints:
        if not 1 <= j <= n:
            raise ModelError(f"joint {j} does not exist (the model has joints 1..{n})", file,
                             "nongeometric.joints")
    values = table.get("values", {})
    if not isinstance(values, dict):
        raise ModelError("expected a table {name = value}", file, "nongeometric.values")
    names = harmonic_names(joints, order) + (compliance_names(joints) if compliance else [])
    terms = {name: 0.0 for name in names}
    for name, v in values.items():
        key = f"nongeometric.values.{name}"
        why = term_problem(name, n)
        if why:
            raise ModelError(why, file, key)
        terms[name] = _number(v, file, key)
    sds = {}
    for key, default, kind in (("prior", HARMONIC_PRIOR_DEG, "hs"),
                               ("prior_compliance", COMPLIANCE_PRIOR_DEG_PER_NM, "g")):
        sd = _number(table.get(key, default), file, f"nongeometric.{key}")
        if sd < 0:
            raise ModelError("a prior sd must be positive (or 0 for none)", file,
                             f"nongeometric.{key}")
        if sd > 0:
            sds.update({k: sd for k in terms if (parse_term(k)[1] == "g") == (kind == "g")})
    model = replace(model, terms=terms)
    model = model.with_identified([*model.identified, *terms])
    return replace(model, prior={**model.prior, **sds})


def _prior_from_table(table, model, file) -> tuple:
    """``(prior, measured)``: ``length``/``angle`` sd for every identified parameter, ``parameter``
    overrides (``name = sd``, 0: none), ``measured`` (names whose sd is a measurement)."""
    if table is None:
        return {}, ()
    _check_keys(table, {"length", "angle", "parameter", "measured"}, file, "prior")
    out = {}
    for name in model.identified:
        if parse_term(name):
            continue  # the joint-error terms' prior is [nongeometric].prior
        key = "angle" if model.is_angle(name) else "length"
        if key in table:
            out[name] = _number(table[key], file, f"prior.{key}")
    per = table.get("parameter", {})
    if not isinstance(per, dict):
        raise ModelError("expected a table {name = sd}", file, "prior.parameter")
    for name, sd in per.items():
        if name not in model.identified:
            raise ModelError("not an identified parameter of this model", file,
                             f"prior.parameter.{name}")
        out[name] = _number(sd, file, f"prior.parameter.{name}")
    for name, sd in list(out.items()):
        if sd < 0:
            raise ModelError("a prior sd must be positive (or 0 for none)", file, "prior")
        if sd == 0:
            del out[name]
    measured = table.get("measured", [])
    if not isinstance(measured, list) or any(k not in out for k in measured):
        raise ModelError("expected a list of parameters with a prior sd", file, "prior.measured")
    return out, tuple(measured)


def model_from_toml(path) -> RobotModel:
    """Read a model TOML file `path` (lengths in mm, angles in degrees; see the file formats
    reference). Raises :class:`ModelError` with the file and the key of a malformed entry."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ModelError("no such file", str(path)) from None
    except IsADirectoryError:
        raise ModelError("is a directory, not a model file", str(path)) from None
    except UnicodeDecodeError as exc:
        raise ModelError(f"not UTF-8 text (byte {exc.start})", str(path)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"malformed TOML: {exc}", str(path)) from None
    return model_from_dict(data, source=str(path))


def load_model(spec) -> RobotModel:
    """A model (mm, deg) from `spec`: the path of a model TOML, or the name of a built-in
    model (``"tx60"``, :func:`builtin_models`)."""
    if isinstance(spec, RobotModel):
        return spec
    path = Path(spec)
    if not path.exists() and builtin_model_path(str(spec)) is not None:
        path = builtin_model_path(str(spec))
    if not path.exists():
        raise ModelError(f"no such file, and not a built-in model (built-in: "
                         f"{', '.join(builtin_models())})", str(spec))
    return model_from_toml(path)


def builtin_models() -> list[str]:
    """Names of the models shipped with symcal."""
    return sorted(p.stem for p in MODELS_DIR.glob("*.toml"))


def _fmt(x: float) -> str:
    return repr(float(x))


def model_to_toml(model: RobotModel, path, header: str = "") -> None:
    """Write `model` as TOML [mm, deg] at `path` (atomically), with `header` as leading
    comments."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []
    lines += [f"name = {json.dumps(model.name)}",
              'units = { length = "mm", angle = "deg" }', ""]
    n = model.n_joints
    ident = set(model.identified)
    if not np.allclose(model.base, np.eye(4), atol=0, rtol=0):
        lines += ["# base frame -> first MDH frame (z = joint 1 axis), never identified",
                  "[base]", "matrix = ["]
        lines += [f"    [{', '.join(_fmt(v) for v in row)}]," for row in model.base]
        lines += ["]", ""]
    for i in range(n + 1):
        lines.append("[[link]]" if i < n else "[tool]")
        for k, v in zip(KINDS, model.nominal[i]):
            lines.append(f"{k} = {_fmt(v)}")
        if i < n:
            lo, hi = model.limits[i]
            if model.is_prismatic(i + 1):
                lines.append('type = "prismatic"')
            lines.append(f"limits = [{_fmt(lo)}, {_fmt(hi)}]")
        kinds = [k for k in KINDS if f"{k}{i + 1}" in ident]
        lines.append("identify = [" + ", ".join(f'"{k}"' for k in kinds) + "]")
        if i == n and model.tool_kind != "frame":
            lines.append(f'kind = "{model.tool_kind}"   # only the tool origin is modelled')
        lines.append("")
    lines += ["[bounds]", f"length = {_fmt(model.default_bounds[0])}",
              f"angle = {_fmt(model.default_bounds[1])}"]
    if model.bound_overrides:
        lines += ["", "[bounds.parameter]"]
        lines += [f"{k} = [{_fmt(lo)}, {_fmt(hi)}]" for k, (lo, hi) in model.bound_overrides.items()]
    prior = {k: v for k, v in model.prior.items() if k in model.identified and not parse_term(k)}
    if prior:
        m = ", ".join(f'"{k}"' for k in model.prior_measured if k in prior)  # measurements
        lines += ["", "# Gaussian prior sd of the deviations [mm or deg] (a MAP solve)"] + (
            ["[prior]", f"measured = [{m}]", ""] if m else []) + ["[prior.parameter]"]
        lines += [f"{k} = {_fmt(v)}" for k, v in prior.items()]
    if model.terms:
        lines += ["", "# joint-error terms: joint j's angle + h<j>s<k> sin(k q_j) + h<j>c<k> "
                  "cos(k q_j) [deg]", "# + c<j> tau_j(q) [deg/(N m)], tau_j the gravity torque "
                  "of the [[mass]] tables (without: 1 kg at the middle of every link)",
                  "[nongeometric]"]
        for key, comp in (("prior", False), ("prior_compliance", True)):
            sds = [model.prior.get(k, 0.0) for k in model.terms
                   if (parse_term(k)[1] == "g") == comp]
            if sds:
                lines.append(f"{key} = {_fmt(max(sds, key=sds.count))}")
        lines += ["", "[nongeometric.values]"]
        lines += [f"{k} = {_fmt(v)}" for k, v in model.terms.items()]
    if model.masses:
        lines += ["", "# point masses for the compliance terms' gravity torques: kg at xyz [mm] in",
                  "# MDH frame `frame` (the body joint `frame` moves); from the URDF's <inertial>"]
        for frame, kg, x, y, z in model.masses:
            lines += ["[[mass]]", f"frame = {frame}", f"kg = {_fmt(kg)}",
                      f"xyz = [{_fmt(x)}, {_fmt(y)}, {_fmt(z)}]"]
    with atomic_write(path) as fh:
        fh.write("\n".join(lines) + "\n")
