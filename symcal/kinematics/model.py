"""Robot models: links, parameter names, nominal values, bounds and joint limits.

A model is read from TOML (see ``models/tx60.toml`` and
:mod:`symcal.kinematics.model_toml`) and is immutable. Every
value in a model is in the file units: millimetres and degrees. The chain
(:mod:`symcal.kinematics.chain`) converts to radians internally.

The parameter vector of a model with ``n`` joints holds, for each of the
``n + 1`` frames (the joints and then the tool), the five MDH parameters
``theta, d, a, alpha, beta`` in that order. Names carry the frame index:
``theta2``, ``d3``, ``a7`` (the tool of a 6-joint robot is frame 7).

After them come the model's optional **joint-error terms** (non-geometric):
``h{j}s{k}`` and ``h{j}c{k}`` add ``a sin(k q_j)`` and ``b cos(k q_j)`` [deg]
to joint ``j``'s angle (encoder and bearing eccentricity, transmission error,
the part of gravity compliance that follows the joint's own angle), ``k`` from
1 to :data:`MAX_HARMONIC`. ``h2s1`` is joint 2, ``sin(q_2)``.

A joint is **revolute** (``T = Rz(theta + q) Tz(d) Tx(a) Rx(alpha) Ry(beta)``,
``q`` in degrees) or **prismatic** (``T = Rz(theta) Tz(d + q) Tx(a) Rx(alpha)
Ry(beta)``, ``q`` in mm, limits in mm). A revolute joint's zero offset is its
``theta``, a prismatic joint's is its ``d`` (:func:`joint_offset_name`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..models import MODELS_DIR

__all__ = ["KINDS", "ANGLE_KINDS", "TOOL_KINDS", "MAX_HARMONIC", "HARMONIC_PRIOR_DEG", "COMPLIANCE_PRIOR_DEG_PER_NM", "RobotModel",
           "builtin_model_path", "harmonic_names", "compliance_names", "parse_term", "is_term",
           "term_problem", "JOINT_TYPES", "joint_offset_name"]

#: The joint types a model may have.
JOINT_TYPES = ("revolute", "prismatic")

#: The five MDH parameter kinds of one frame, in vector order.
KINDS = ("theta", "d", "a", "alpha", "beta")
ANGLE_KINDS = frozenset({"theta", "alpha", "beta"})
_NAME_RE = re.compile(r"^(theta|d|a|alpha|beta)([1-9][0-9]*)$")
#: What the tool frame stands for: a 6-D frame (a camera) or a point (a ball, a probe tip).
TOOL_KINDS = ("frame", "point")
#: The highest harmonic order a joint-error term may have.
MAX_HARMONIC = 4
#: Start [deg] of the joint-error terms' prior scale. The evidence loop moves
#: it to what the data say (tests/test_nongeometric.py checks that the chosen
#: scale does not depend on it); with ``--prior fixed`` it is the prior sd.
HARMONIC_PRIOR_DEG = 0.1
#: Start [deg/(N m)] of the compliance terms' prior scale, as
#: :data:`HARMONIC_PRIOR_DEG`: a harmonic-drive joint of 1e4 N m/rad under the
#: proxy's torques.
COMPLIANCE_PRIOR_DEG_PER_NM = 0.01
_TERM_RE = re.compile(r"^h([1-9][0-9]*)([sc])([1-9][0-9]*)$|^c([1-9][0-9]*)$")


def parse_term(name: str):
    """``(joint, kind, order)`` of a joint-error term name, or None.

    ``kind`` is ``"s"`` or ``"c"`` for a harmonic (``h2s1`` -> ``(2, "s", 1)``)
    and ``"g"`` for a gravity compliance (``c2`` -> ``(2, "g", 1)``).
    """
    m = _TERM_RE.match(name)
    if not m:
        return None
    if m.group(4):
        return (int(m.group(4)), "g", 1)
    return (int(m.group(1)), m.group(2), int(m.group(3)))


def term_problem(name: str, n_joints: int) -> str | None:
    """Why `name` is not a joint-error term of an `n_joints`-joint model, or None."""
    t = parse_term(name)
    if t is None:
        return ("not a joint-error term (h<joint>s<k> or h<joint>c<k>: h2s1 is joint 2, sin q; "
                "c<joint>: its compliance)")
    if not 1 <= t[0] <= n_joints:
        return f"joint {t[0]} does not exist (the model has joints 1..{n_joints})"
    if not 1 <= t[2] <= MAX_HARMONIC:
        return f"order {t[2]}: orders are 1..{MAX_HARMONIC}"
    return None


def is_term(name: str) -> bool:
    """True for a joint-error term (``h2s1``, ``c2``), False for an MDH parameter."""
    return _TERM_RE.match(name) is not None


def _term_order(name: str):
    j, sc, k = parse_term(name)
    return (sc == "g", j, k, sc != "s")


def compliance_names(joints) -> list[str]:
    """The compliance terms of `joints` (1-based): ``c1, c2, ...``."""
    return [f"c{j}" for j in joints]


def harmonic_names(joints, order: int) -> list[str]:
    """The sin and cos terms of `joints` (1-based) up to `order`, in vector order."""
    return sorted((f"h{j}{sc}{k}" for j in joints for k in range(1, order + 1) for sc in "sc"),
                  key=_term_order)


def joint_offset_name(model, j: int) -> str:
    """The parameter that is joint `j`'s (1-based) zero offset: ``theta{j}`` for a revolute
    joint, ``d{j}`` for a prismatic one (its ``theta`` is then a fixed twist of the frame)."""
    return f"d{j}" if model.is_prismatic(j) else f"theta{j}"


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
        ``prior_measured`` names those whose sd is a measurement (the hand-eye
        step's std of the camera mount), not a tolerance: the evidence loop
        holds them at their sd instead of rescaling them.
    tool_kind : {"frame", "point"}
        ``point``: only the tool origin matters (a ball or probe tip; its
        offset from the last joint frame is ``a_n, a_{n+1}, d_{n+1}`` when
        imported from a URDF); ``frame``: a 6-D tool such as a camera.
    terms : dict
        ``{name: value}`` [deg]: the joint-error terms of the chain (see the
        module's docstring), in vector order after the MDH parameters. Empty
        by default: a purely geometric model.
    masses : tuple
        ``((frame, kg, x, y, z), ...)``: point masses [kg] at ``x, y, z`` [mm]
        in MDH frame ``frame`` (1..n: the body that joint ``frame`` moves), for
        the gravity torques of the compliance terms: the URDF's ``<inertial>``
        elements, or a model file's ``[[mass]]`` tables. Empty: the proxy of
        1 kg at the middle of every link (:func:`symcal.kinematics.chain.gravity_torques_sx`).
    joint_types : tuple of str
        ``"revolute"`` or ``"prismatic"`` per joint; empty: every joint revolute. A
        prismatic joint's value and limits are in mm (the chain's internal joint vector
        carries every joint's file value times pi/180, undone inside the chain for a
        prismatic joint, so every caller converts joint values alike).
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
    terms: dict = field(default_factory=dict)
    masses: tuple = ()
    joint_types: tuple = ()
    prior_measured: tuple = ()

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
        n = nominal.shape[0] - 1
        for name in self.terms:
            why = term_problem(name, n)
            if why:
                raise InputError(f"joint-error term {name!r}: {why}")
        terms = {k: float(self.terms[k]) for k in sorted(self.terms, key=_term_order)}
        object.__setattr__(self, "terms", terms)
        masses = tuple((int(m[0]), *(float(v) for v in m[1:5])) for m in self.masses)
        for m in masses:
            if not 1 <= m[0] <= n or not m[1] > 0 or not np.all(np.isfinite(m[1:])):
                raise InputError(f"mass {m}: expected (frame 1..{n}, kg > 0, x, y, z mm)")
        object.__setattr__(self, "masses", masses)
        types = tuple(str(t) for t in self.joint_types)
        if types and (len(types) != n or any(t not in JOINT_TYPES for t in types)):
            raise InputError(f"joint_types: expected {n} of {', '.join(JOINT_TYPES)}, got "
                             f"{types}")
        object.__setattr__(self, "joint_types", types if "prismatic" in types else ())
        for name in terms:
            if self.is_prismatic(parse_term(name)[0]):
                raise InputError(f"joint-error term {name!r}: joint {parse_term(name)[0]} is "
                                 "prismatic (the terms follow a revolute joint's angle)")

    @property
    def prismatic(self) -> tuple:
        """Which joints are prismatic, shape (n_joints,) of bool."""
        return tuple(t == "prismatic" for t in self.joint_types) or (False,) * self.n_joints

    def is_prismatic(self, j: int) -> bool:
        """Whether joint `j` (1-based) is prismatic."""
        return bool(self.joint_types) and self.joint_types[j - 1] == "prismatic"

    @property
    def has_compliance(self) -> bool:
        return any(parse_term(n)[1] == "g" for n in self.terms)

    @property
    def gravity_masses(self) -> tuple:
        """The masses the chain's gravity torques use: ``masses`` when it has compliance
        terms, else () (the chain does not depend on them)."""
        return self.masses if self.has_compliance else ()

    @property
    def term_spec(self) -> tuple:
        """``((joint, "s" | "c", order), ...)`` of the joint-error terms, in vector order."""
        return tuple(parse_term(n) for n in self.terms)

    @property
    def kinematic_key(self) -> bytes:
        """Bytes that identify the kinematics (nominal values, base, terms), for caches."""
        key = self.nominal.tobytes() + self.base.tobytes()
        if self.joint_types:
            key += repr(self.joint_types).encode()
        if self.terms:
            key += repr((tuple(self.terms.items()), self.gravity_masses)).encode()
        return key

    # -- names ---------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return self.nominal.shape[0] - 1

    @property
    def n_geometric(self) -> int:
        """``5 (n_joints + 1)``: the MDH parameters, first in the vector."""
        return 5 * (self.n_joints + 1)

    @property
    def n_params(self) -> int:
        """Length of the full parameter vector: MDH parameters and joint-error terms."""
        return self.n_geometric + len(self.terms)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """All parameter names in vector order: ``5 (n_joints + 1)`` MDH, then the terms."""
        return (tuple(f"{k}{i + 1}" for i in range(self.n_joints + 1) for k in KINDS)
                + tuple(self.terms))

    def index(self, name: str) -> int:
        """Position of parameter `name` in the full parameter vector."""
        if name in self.terms:
            return self.n_geometric + list(self.terms).index(name)
        m = _NAME_RE.match(name)
        if not m or int(m.group(2)) > self.n_joints + 1:
            hint = (f"; joint-error terms of this model: {' '.join(self.terms)}"
                    if self.terms else "")
            raise InputError(
                f"unknown parameter {name!r}: names are theta|d|a|alpha|beta "
                f"followed by 1..{self.n_joints + 1}{hint}")
        return (int(m.group(2)) - 1) * 5 + KINDS.index(m.group(1))

    @staticmethod
    def is_angle(name: str) -> bool:
        """True for theta, alpha and beta parameters and the joint-error terms (degrees)."""
        if _TERM_RE.match(name):
            return True
        return _NAME_RE.match(name).group(1) in ANGLE_KINDS

    @staticmethod
    def unit(name: str) -> str:
        t = parse_term(name)
        if t is not None and t[1] == "g":
            return "deg/Nm"
        return "deg" if RobotModel.is_angle(name) else "mm"

    @property
    def identified_index(self) -> np.ndarray:
        """Positions of the identified parameters in the full vector."""
        return np.array([self.index(n) for n in self.identified], dtype=int)

    # -- values --------------------------------------------------------------
    def nominal_vector(self) -> np.ndarray:
        """Full parameter vector, shape (:attr:`n_params`,), [mm, deg]."""
        return np.concatenate([self.nominal.reshape(-1),
                               np.fromiter(self.terms.values(), float, len(self.terms))])

    def value(self, name: str) -> float:
        return float(self.nominal_vector()[self.index(name)])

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
        g = self.n_geometric
        return replace(self, nominal=flat[:g].reshape(self.nominal.shape),
                       terms=dict(zip(self.terms, flat[g:].tolist())), name=name or self.name)

    def with_terms(self, names, *, identify: bool = True) -> "RobotModel":
        """A copy with joint-error terms `names` added (value 0 where new).

        With `identify`, the new terms join the identified parameters.
        """
        names = list(names)
        terms = {**{n: 0.0 for n in names}, **self.terms}
        model = replace(self, terms=terms)
        return model.with_identified([*self.identified, *names]) if identify else model

    def with_term_structure(self, other: "RobotModel") -> "RobotModel":
        """A copy whose chain has `other`'s joint-error terms (values kept where present,
        0 where new), so that `other`'s parameter vector fits this model's chain: a
        nominal model beside a calibrated one with terms."""
        if tuple(self.terms) == tuple(other.terms):
            return self
        return replace(self, terms={k: self.terms.get(k, 0.0) for k in other.terms})

    def geometric(self) -> "RobotModel":
        """A copy without joint-error terms (and without them in `identified` and `prior`)."""
        return replace(self, terms={},
                       identified=tuple(n for n in self.identified if not is_term(n)),
                       prior={k: v for k, v in self.prior.items() if not is_term(k)},
                       bound_overrides={k: v for k, v in self.bound_overrides.items()
                                        if not is_term(k)})

    def with_identified(self, names) -> "RobotModel":
        """A copy that identifies `names` (put in parameter-vector order)."""
        names = list(names)
        for n in names:
            self.index(n)
        order = sorted(set(names), key=self.index)
        return replace(self, identified=tuple(order))


