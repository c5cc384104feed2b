"""Robot models: links, parameter names, nominal values, bounds and joint limits.

A model is read from TOML (see ``models/tx60.toml`` and
:mod:`symcal.kinematics.model_toml`) and is immutable. Every
value in a model is in the file units: millimetres and degrees. The chain
(:mod:`symcal.kinematics.chain`) converts to radians internally.

The parameter vector of a model with ``n`` joints holds, for each of the
``n + 1`` frames (the joints and then the tool), the five MDH parameters
``theta, d, a, alpha, beta`` in that order. Names carry the frame index:
``theta2``, ``d3``, ``a7`` (the tool of a 6-joint robot is frame 7).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..models import MODELS_DIR

__all__ = ["KINDS", "ANGLE_KINDS", "TOOL_KINDS", "RobotModel", "builtin_model_path"]

#: The five MDH parameter kinds of one frame, in vector order.
KINDS = ("theta", "d", "a", "alpha", "beta")
ANGLE_KINDS = frozenset({"theta", "alpha", "beta"})
_NAME_RE = re.compile(r"^(theta|d|a|alpha|beta)([1-9][0-9]*)$")
#: What the tool frame stands for: a 6-D frame (a camera) or a point (a ball, a probe tip).
TOOL_KINDS = ("frame", "point")


def builtin_model_path(name: str) -> Path | None:
    """Path of a model shipped with symcal (``"tx60"``), or None."""
    path = MODELS_DIR / f"{name}.toml"
    return path if path.is_file() else None


@dataclass(frozen=True)
class RobotModel:
    """An n-joint revolute serial robot with a tool frame.

    Attributes
    ----------
    name : str
        Human-readable name.
    nominal : ndarray, shape (n_joints + 1, 5), [mm, deg]
        ``theta d a alpha beta`` of every joint and, in the last row, the tool.
    limits : ndarray, shape (n_joints, 2), [deg]
        Lower and upper joint limits.
    identified : tuple of str
        Names of the parameters to identify, in parameter-vector order.
    default_bounds : tuple (float, float)
        Symmetric half-widths of the deviation bounds for lengths [mm] and
        angles [deg].
    bound_overrides : dict
        ``{name: (lower, upper)}`` deviation bounds [mm or deg] that replace
        the default for that parameter.
    source : str
        Where the model came from (a path or ``"<dict>"``).
    base : ndarray, shape (4, 4), [mm]
        Fixed transform from the robot's base frame to the first MDH frame
        (whose z axis is joint 1). Identity by default. It is never
        identified: free sphere or socket centres absorb it.
    prior : dict
        ``{name: sd}`` [mm or deg]: a Gaussian prior on the deviation of that
        parameter (what manufacturing tolerances make plausible). The solve
        adds ``(deviation / sd)^2 / 2`` to its objective: a MAP estimate that
        keeps weakly seen directions near nominal. Empty by default; the
        reported standard deviations are those of the data alone.
    tool_kind : {"frame", "point"}
        ``point``: only the tool origin matters (a ball or probe tip; its
        offset from the last joint frame is ``a_n, a_{n+1}, d_{n+1}`` when
        imported from a URDF); ``frame``: a 6-D tool such as a camera.
    """

    name: str
    nominal: np.ndarray
    limits: np.ndarray
    identified: tuple[str, ...]
    default_bounds: tuple[float, float] = (5.0, 2.0)
    bound_overrides: dict = field(default_factory=dict)
    source: str = "<dict>"
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    prior: dict = field(default_factory=dict)
    tool_kind: str = "frame"

    def __post_init__(self):
        nominal = np.array(self.nominal, dtype=float)
        nominal.setflags(write=False)
        limits = np.array(self.limits, dtype=float)
        limits.setflags(write=False)
        base = np.array(self.base, dtype=float).reshape(4, 4)
        base.setflags(write=False)
        object.__setattr__(self, "nominal", nominal)
        object.__setattr__(self, "limits", limits)
        object.__setattr__(self, "base", base)

    @property
    def kinematic_key(self) -> bytes:
        """Bytes that identify the kinematics (nominal values and base), for caches."""
        return self.nominal.tobytes() + self.base.tobytes()

    # -- names ---------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return self.nominal.shape[0] - 1

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """All ``5 (n_joints + 1)`` parameter names in vector order."""
        return tuple(f"{k}{i + 1}" for i in range(self.n_joints + 1) for k in KINDS)

    def index(self, name: str) -> int:
        """Position of parameter `name` in the full parameter vector."""
        m = _NAME_RE.match(name)
        if not m or int(m.group(2)) > self.n_joints + 1:
            raise InputError(
                f"unknown parameter {name!r}: names are theta|d|a|alpha|beta "
                f"followed by 1..{self.n_joints + 1}")
        return (int(m.group(2)) - 1) * 5 + KINDS.index(m.group(1))

    @staticmethod
    def is_angle(name: str) -> bool:
        """True for theta, alpha and beta parameters (degrees)."""
        return _NAME_RE.match(name).group(1) in ANGLE_KINDS

    @staticmethod
    def unit(name: str) -> str:
        return "deg" if RobotModel.is_angle(name) else "mm"

    @property
    def identified_index(self) -> np.ndarray:
        """Positions of the identified parameters in the full vector."""
        return np.array([self.index(n) for n in self.identified], dtype=int)

    # -- values --------------------------------------------------------------
    def nominal_vector(self) -> np.ndarray:
        """Full parameter vector, shape (5 (n_joints + 1),), [mm, deg]."""
        return self.nominal.reshape(-1).copy()

    def value(self, name: str) -> float:
        return float(self.nominal.reshape(-1)[self.index(name)])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Deviation bounds of the identified parameters, [mm or deg].

        Returns
        -------
        lower, upper : ndarray, shape (n_identified,)
        """
        lo, hi = [], []
        for name in self.identified:
            if name in self.bound_overrides:
                a, b = self.bound_overrides[name]
            else:
                w = self.default_bounds[1] if self.is_angle(name) else self.default_bounds[0]
                a, b = -w, w
            lo.append(a)
            hi.append(b)
        return np.array(lo, dtype=float), np.array(hi, dtype=float)

    def with_bounds(self, overrides: dict | None = None, *, default=None) -> "RobotModel":
        """A copy with bound overrides merged in (``{**old, **new}``)."""
        overrides = dict(overrides or {})
        for name in overrides:
            if name not in self.identified:
                raise InputError(f"bound on {name!r}, which the model does not identify "
                                 f"(identified: {' '.join(self.identified)})")
        return replace(self, bound_overrides={**self.bound_overrides, **overrides},
                       default_bounds=self.default_bounds if default is None else default)

    def with_deviations(self, deviations: dict, name: str | None = None) -> "RobotModel":
        """A copy whose nominal values are shifted by ``{name: deviation}``."""
        flat = self.nominal_vector()
        for key, dev in deviations.items():
            flat[self.index(key)] += float(dev)
        return replace(self, nominal=flat.reshape(self.nominal.shape),
                       name=name or self.name)

    def with_identified(self, names) -> "RobotModel":
        """A copy that identifies `names` (put in parameter-vector order)."""
        names = list(names)
        for n in names:
            self.index(n)
        order = sorted(set(names), key=self.index)
        return replace(self, identified=tuple(order))


