"""symcal: kinematic calibration of serial robots from closed-loop constraints.

One import gives the names a user needs::

    import symcal
    model = symcal.load_model("tx60")
    campaign = symcal.campaign_from_csv("campaign.csv", n_joints=model.n_joints)
    result = symcal.Identification(model, campaign).solve(symcal.SolveOptions())

``import symcal`` is light: every name below is resolved on first use (a module
``__getattr__``, SPEC 1), so the import itself loads no CasADi, OpenCV, cvxpy,
matplotlib or yourdfpy. The names listed in ``__all__`` are the public API (the
reference documents each); every other module and name is internal and may change.
"""

from __future__ import annotations

import importlib

from .errors import CampaignError, InputError, ModelError, SymcalError

__version__ = "0.1.0"

#: Public name -> (module, attribute), in the order of the pipeline and of the API reference.
_LAZY = {
    # robot models
    "RobotModel": ("symcal.kinematics.model", "RobotModel"),
    "load_model": ("symcal.kinematics.model_toml", "load_model"),
    "model_from_toml": ("symcal.kinematics.model_toml", "model_from_toml"),
    "model_to_toml": ("symcal.kinematics.model_toml", "model_to_toml"),
    "builtin_models": ("symcal.kinematics.model_toml", "builtin_models"),
    "model_from_urdf": ("symcal.robots.urdf", "model_from_urdf"),
    "export_urdf": ("symcal.robots.urdf_export", "export_urdf"),
    # campaigns
    "Campaign": ("symcal.measurements.campaign", "Campaign"),
    "campaign_from_csv": ("symcal.measurements.campaign_csv", "campaign_from_csv"),
    "campaign_to_csv": ("symcal.measurements.campaign_csv", "campaign_to_csv"),
    "campaign_from_mukca": ("symcal.measurements.importers.mukca", "campaign_from_mukca"),
    "split_campaign": ("symcal.use.evaluate", "split_campaign"),
    # identification
    "Identification": ("symcal.fit.identify", "Identification"),
    "SolveOptions": ("symcal.fit.options", "SolveOptions"),
    "Result": ("symcal.fit.result", "Result"),
    "result_from_json": ("symcal.fit.result", "result_from_json"),
    # analysis
    "analyze_campaign": ("symcal.analysis.identifiability", "analyze_campaign"),
    "AnalysisSettings": ("symcal.analysis.identifiability", "AnalysisSettings"),
    # planning
    "plan_campaign": ("symcal.planning.plan", "plan_campaign"),
    "PlanSettings": ("symcal.planning.plan", "PlanSettings"),
    "plan_contact": ("symcal.planning.contact", "plan_contact"),
    "ContactSettings": ("symcal.planning.contact", "ContactSettings"),
    "choose_rows": ("symcal.planning.choose", "choose_rows"),
    # vision
    "Camera": ("symcal.vision.camera", "Camera"),
    "camera_from_file": ("symcal.vision.camera", "camera_from_file"),
    "board_from_spec": ("symcal.vision.boards", "board_from_spec"),
    "calibrate_camera": ("symcal.vision.calibrate", "calibrate_camera"),
    "measure_sphere": ("symcal.vision.detect", "measure_sphere"),
    "measure_images": ("symcal.vision.measure", "measure_images"),
    "campaign_from_measurements": ("symcal.vision.measure", "campaign_from_measurements"),
    # simulation
    "SimulationSettings": ("symcal.sim.simulate", "SimulationSettings"),
    "simulate_campaign": ("symcal.sim.simulate", "simulate_campaign"),
    "add_noise": ("symcal.sim.simulate", "add_noise"),
    "paper_deviations": ("symcal.sim.truth", "paper_deviations"),
    "truth_from_json": ("symcal.sim.truth", "truth_from_json"),
    "run_monte_carlo": ("symcal.sim.montecarlo", "run"),
    "NoiseStudy": ("symcal.sim.montecarlo", "NoiseStudy"),
    # using a calibration
    "compensate": ("symcal.use.compensate", "compensate"),
    "targets_from_csv": ("symcal.use.compensate", "targets_from_csv"),
    "verify_parameters": ("symcal.use.verify", "verify_parameters"),
    "VerifySettings": ("symcal.use.verify", "VerifySettings"),
    "error_map": ("symcal.use.errormap", "error_map"),
    "evaluate_contacts": ("symcal.use.evaluate", "evaluate_contacts"),
}

__all__ = [*_LAZY, "SymcalError", "InputError", "ModelError", "CampaignError", "__version__"]


def __getattr__(name: str):
    """Import a public name's module on first use (PEP 562)."""
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'symcal' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value  # later look-ups are plain attribute reads
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
