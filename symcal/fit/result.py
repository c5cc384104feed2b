"""The frozen result of an identification, with JSON in and out."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .._io import atomic_write, read_json
from ..errors import InputError

__all__ = ["Result", "result_from_json"]


def _clean(obj):
    """JSON-safe copy: NaN and inf become None, numpy scalars become floats."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


@dataclass(frozen=True)
class Result:
    """Outcome of :meth:`symcal.fit.identify.Identification.solve`.

    Attributes
    ----------
    success : bool
        IPOPT converged. When False the values are *not* a calibration.
    status : str
        IPOPT's own return status.
    verdict : str
        ``calibrated``, ``poor fit``, ``not identifiable``, ``not measured`` or
        ``not converged``
        (:data:`symcal.fit.identify.VERDICTS`). Only ``calibrated`` is a calibration.
    verdict_reason : str
        One sentence saying why, naming likely unit mistakes.
    parameters : dict
        ``{name: {nominal, identified, deviation, std, lower, upper, at_bound, unit}}``
        in mm or deg.
    spheres : dict
        ``{group: [x, y, z]}`` identified sphere centres, base frame [mm].
    residuals : dict
        RMS per kind [mm], rows used and rejected, rejected CSV line numbers.
    analysis : dict
        Rank, condition number and the other figures of the solve's Jacobian.
    warnings : list of str
    solver : dict
        Iterations, timings [s], the sigmas and whether bounds were applied.
    model, campaign : str
    x : list of float
        The decision vector (for warm starts).
    covariance : dict
        ``{names, matrix}``: the covariance of the identified parameters that
        no bound holds [mm, deg], scaled like the std (``max(1, sigma_0)``),
        rows and columns in the order of `names`; null where unidentifiable.
    provenance : dict
        What made it: symcal's version, the command line, the date (UTC), and
        the path and SHA-256 of each input file (written by the command line).
    instruments : dict
        For a tracker campaign: ``stations`` (each instrument <- base transform:
        ``rotation``, ``rotation_vector_deg``, ``translation_mm``) and ``targets``
        (each offset in the flange frame, ``offset_mm``, and a pose target's
        ``rotation`` and ``quaternion``); empty otherwise.
    """

    success: bool
    status: str
    parameters: dict
    spheres: dict
    residuals: dict
    verdict: str = "not converged"
    verdict_reason: str = ""
    analysis: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    solver: dict = field(default_factory=dict)
    model: str = ""
    campaign: str = ""
    x: list = field(default_factory=list)
    covariance: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    instruments: dict = field(default_factory=dict)

    @property
    def calibrated(self) -> bool:
        """True only for the verdict ``calibrated``."""
        return self.verdict == "calibrated"

    def deviations(self) -> dict:
        """``{name: identified deviation}`` [mm or deg]."""
        return {k: v["deviation"] for k, v in self.parameters.items()}

    def std(self) -> dict:
        return {k: v["std"] for k, v in self.parameters.items()}

    def to_dict(self) -> dict:
        return _clean({
            "success": self.success, "status": self.status, "verdict": self.verdict,
            "verdict_reason": self.verdict_reason, "model": self.model,
            "campaign": self.campaign, "parameters": self.parameters, "spheres": self.spheres,
            "residuals": self.residuals, "analysis": self.analysis, "warnings": self.warnings,
            "solver": self.solver, "covariance": self.covariance, "x": self.x,
            "provenance": self.provenance,
            **({"instruments": self.instruments} if self.instruments else {}),
        })

    def to_json(self, path) -> None:
        """Write atomically: a failure never leaves a partial file."""
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False)
        with atomic_write(path) as fh:
            fh.write(text + "\n")


def result_from_json(path) -> Result:
    """Read a result JSON written by :meth:`Result.to_json` (``symcal solve --out``).

    Parameters
    ----------
    path : str or path
        The result JSON (lengths in mm, angles in degrees).

    Raises
    ------
    InputError
        Naming the file and the key that is missing or malformed.
    """
    path = Path(path)
    data = read_json(path, "a symcal result JSON")
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a symcal result JSON (expected an object)")
    for key in ("success", "status", "parameters"):
        if key not in data:
            raise InputError(f"{path}: missing key {key!r}; not a symcal result")
    params = data["parameters"]
    if not isinstance(params, dict):
        raise InputError(f"{path}: 'parameters' must be an object")
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    for name, entry in params.items():
        if not isinstance(entry, dict) or not number(entry.get("deviation")):
            raise InputError(f"{path}: parameters.{name}.deviation: expected a finite number")
        if entry.get("std") is not None and not number(entry["std"]):
            raise InputError(f"{path}: parameters.{name}.std: expected a number or null")
    spheres = data.get("spheres", {})
    if not isinstance(spheres, dict) or not all(
            isinstance(v, list) and len(v) == 3 and all(number(x) for x in v)
            for v in spheres.values()):
        raise InputError(f"{path}: 'spheres' must map each group to [x, y, z] in mm")
    for key, kind in (("residuals", dict), ("analysis", dict), ("solver", dict),
                      ("warnings", list)):
        if not isinstance(data.get(key, kind()), kind):
            raise InputError(f"{path}: {key!r} must be a JSON {'object' if kind is dict else 'list'}")
    if not isinstance(data["success"], bool):
        raise InputError(f"{path}: 'success' must be true or false")
    verdict = data.get("verdict", "calibrated" if data["success"] is True else "not converged")
    if not isinstance(verdict, str):
        raise InputError(f"{path}: 'verdict' must be a string")
    return Result(success=data["success"] is True, status=str(data["status"]), parameters=params,
                  verdict=verdict, verdict_reason=str(data.get("verdict_reason", "")),
                  spheres=data.get("spheres", {}), residuals=data.get("residuals", {}),
                  analysis=data.get("analysis", {}), warnings=data.get("warnings", []),
                  solver=data.get("solver", {}), model=data.get("model", ""),
                  campaign=data.get("campaign", ""), x=data.get("x", []),
                  covariance=data.get("covariance", {}) if isinstance(data.get("covariance", {}),
                                                                       dict) else {},
                  provenance=data.get("provenance", {}) if isinstance(data.get("provenance", {}),
                                                                       dict) else {},
                  instruments=data.get("instruments", {}) if isinstance(
                      data.get("instruments", {}), dict) else {})
