"""The truth of a simulation: the true robot's deviations and the truth file.

``Truth`` holds what the simulation knew (deviations, sphere centres, the
settings), so that a solve can be scored against it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, read_json
from ..errors import InputError
from ..kinematics.model import RobotModel
from ..models import MODELS_DIR

__all__ = ["Truth", "paper_deviations", "deviations_from_file", "random_deviations",
           "truth_to_json", "truth_from_json"]


@dataclass(frozen=True)
class Truth:
    """The ground truth of a simulated campaign.

    Attributes
    ----------
    model_name : str
    deviations : dict
        ``{name: deviation}`` [mm or deg] from the nominal model.
    spheres : dict
        ``{group: [x, y, z]}`` sphere centres in the base frame [mm].
    settings : dict
        The :class:`SimulationSettings` used.
    campaign : dict
        The campaign it is the truth of, as ``symcal simulate`` wrote it: ``{path, sha256,
        fingerprint, rows, model, parameters}`` (the file's SHA-256, the
        :func:`symcal.fit.belongs.campaign_fingerprint` of its rows); empty in older files.
    """

    model_name: str
    deviations: dict
    spheres: dict
    settings: dict = field(default_factory=dict)
    campaign: dict = field(default_factory=dict)

    def parameters(self, model: RobotModel) -> np.ndarray:
        """The true full parameter vector [mm, deg]."""
        return model.with_deviations(self.deviations).nominal_vector()


def paper_deviations() -> dict:
    """The TX60 deviations of the paper's Table 2 (plus illustrative tool values)."""
    return deviations_from_file(MODELS_DIR / "tx60_table2.json")


def deviations_from_file(path) -> dict:
    """``{name: deviation}`` from a JSON file with a ``deviations`` table (a truth file works)."""
    return _deviations_from_data(read_json(path, "a JSON deviations file"), Path(path))


def _deviations_from_data(data, path) -> dict:
    devs = data.get("deviations") if isinstance(data, dict) else None
    if not isinstance(devs, dict):
        raise InputError(f"{path}: expected a JSON object with a 'deviations' table")
    out = {}
    for k, v in devs.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise InputError(f"{path}: deviations.{k}: expected a finite number, got {v!r}")
        out[k] = float(v)
    return out


def random_deviations(model: RobotModel, rng, length_sd: float = 0.3,
                      angle_sd: float = 0.05) -> dict:
    """Gaussian deviations [mm, deg] for every identified parameter, inside the bounds."""
    lo, hi = model.bounds()
    out = {}
    for name, a, b in zip(model.identified, lo, hi):
        sd = angle_sd if model.is_angle(name) else length_sd
        out[name] = float(np.clip(rng.normal(0.0, sd), 0.5 * a, 0.5 * b))
    return out


def truth_to_json(truth: Truth, path) -> None:
    data = {"model": truth.model_name, "deviations": truth.deviations,
            "spheres": truth.spheres, "settings": truth.settings}
    if truth.campaign:
        data["campaign"] = truth.campaign
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=2)
        fh.write("\n")


def truth_from_json(path) -> Truth:
    """Read the truth file of ``symcal simulate --truth`` (deviations [mm, deg], spheres).

    Parameters
    ----------
    path : str or path
        The truth JSON.
    """
    path = Path(path)
    data = read_json(path, "a symcal truth JSON")
    devs = _deviations_from_data(data, path)
    spheres = data.get("spheres", {})
    if not isinstance(spheres, dict):
        raise InputError(f"{path}: 'spheres' must be a table")
    campaign = data.get("campaign", {})
    return Truth(str(data.get("model", "")), devs, spheres, data.get("settings", {}),
                 campaign if isinstance(campaign, dict) else {})
