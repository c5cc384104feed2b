"""Bounds on the deviations: ``--bound NAME=LOWER:UPPER`` and bounds files.

A bounds file holds a ``[bounds]`` table as in a model file; every error names the file
and the key (``bounds.length``) or the specification.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path

from ..errors import InputError, ModelError
from .model import _NAME_RE, KINDS, RobotModel
from .model_toml import _check_keys, model_from_dict

__all__ = ["bounds_from_specs", "bounds_from_toml"]


def bounds_from_specs(specs, model: RobotModel) -> dict:
    """Parse ``["a2=-3:3", ...]`` into ``{name: (lower, upper)}`` deviation bounds.

    Raises
    ------
    InputError
        Naming the offending specification, and for an unknown name the
        parameters the model identifies.
    """
    out = {}
    for spec in specs or []:
        name, eq, rng = (part.strip() for part in spec.partition("="))
        lo_text, colon, hi_text = rng.partition(":")
        if not eq or not colon or not name:
            raise InputError(f"--bound {spec!r}: expected NAME=LOWER:UPPER, e.g. a2=-3:3")
        if name not in model.identified:
            known = f"names are theta|d|a|alpha|beta followed by 1..{model.n_joints + 1}; " \
                if not _NAME_RE.match(name) else ""
            raise InputError(f"--bound {spec!r}: {name!r} is not a parameter this model "
                             f"identifies ({known}identified: {' '.join(model.identified)})")
        try:
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            raise InputError(f"--bound {spec!r}: LOWER and UPPER must be numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi)) or not lo <= 0.0 <= hi or lo == hi:
            raise InputError(f"--bound {spec!r}: need LOWER <= 0 <= UPPER (deviation from nominal)")
        out[name] = (lo, hi)
    return out


def bounds_from_toml(path, model: RobotModel) -> RobotModel:
    """`model` with the bounds of a bounds file applied.

    The file holds a ``[bounds]`` table as in a model file: ``length`` and
    ``angle`` half-widths and an optional ``[bounds.parameter]`` table of
    ``name = [lower, upper]`` deviations.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise ModelError("no such file", str(path)) from None
    except UnicodeDecodeError as exc:
        raise ModelError(f"not UTF-8 text (byte {exc.start})", str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"malformed TOML: {exc}", str(path)) from None
    _check_keys(data, {"bounds"}, str(path), "")
    if "bounds" not in data:
        raise ModelError("missing [bounds] table", str(path), "bounds")
    # Reuse the model loader's checks by loading a copy of the model with these bounds.
    synthetic = {"name": model.name, "link": [], "tool": {}, "bounds": data["bounds"]}
    ident = set(model.identified)
    for i in range(model.n_joints + 1):
        frame = dict(zip(KINDS, (float(v) for v in model.nominal[i])))
        frame["identify"] = [k for k in KINDS if f"{k}{i + 1}" in ident]
        if i < model.n_joints:
            frame["limits"] = [float(v) for v in model.limits[i]]
            synthetic["link"].append(frame)
        else:
            synthetic["tool"] = frame
    loaded = model_from_dict(synthetic, source=str(path))
    return replace(model, default_bounds=loaded.default_bounds,
                   bound_overrides={**model.bound_overrides, **loaded.bound_overrides})
