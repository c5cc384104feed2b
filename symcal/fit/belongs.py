"""One result, one model, one campaign: what a result was solved on, and the checks that the
files a command is given belong together.

A result records (:func:`solved_on`) the model's name, its parameter names, its joint-error
terms and the campaign's fingerprint (a hash of its numbers, not of the file's bytes). Every
command that takes a result beside a model, a campaign, an evaluation or a truth checks them
here; a mismatch is an :class:`~symcal.errors.InputError` of one line naming both files.
"""

from __future__ import annotations

import hashlib

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..kinematics.model import is_term

__all__ = ["campaign_fingerprint", "solved_on", "model_of_result", "check_campaign",
           "check_truth", "truth_campaign_record", "check_truth_campaign",
           "calibration_record", "check_evaluation"]


def campaign_fingerprint(campaign) -> str:
    """SHA-256 of a campaign's rows (kinds, groups, joints, x, y, z, lengths), hex.

    The same rows give the same fingerprint whatever the file's formatting or comments.
    """
    h = hashlib.sha256()
    for arr in (campaign.kind, campaign.group):
        h.update("\x1f".join(map(str, arr)).encode() + b"\x1e")
    for arr in (campaign.q, campaign.xyz, campaign.length):
        a = np.nan_to_num(np.round(np.asarray(arr, float), 9), nan=-1e300)
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def solved_on(model, campaign) -> dict:
    """What a solve ran on: ``{model, n_joints, parameters, terms, campaign_sha256,
    campaign_rows, groups}`` (the model's name, every parameter name in vector order, its
    joint-error terms, the campaign's :func:`campaign_fingerprint`, its rows and groups)."""
    return {"model": model.name, "n_joints": int(model.n_joints),
            "parameters": list(model.parameter_names), "terms": list(model.terms),
            "campaign_sha256": campaign_fingerprint(campaign),
            "campaign_rows": int(campaign.n_rows),
            "groups": sorted(set(map(str, campaign.group[campaign.kind != "spacing"])))}


def _record(result) -> dict:
    rec = result.solver.get("solved_on") if isinstance(result.solver, dict) else None
    return rec if isinstance(rec, dict) else {}


def model_of_result(result, model, result_path, model_path):
    """The model `result` was solved on: `model` with the result's joint-error terms, and the
    result's parameters as its identified ones.

    Parameters
    ----------
    result : Result
    model : RobotModel
        The nominal model given with the result (``--model``).
    result_path, model_path : str
        The two files, named in the error.

    Raises
    ------
    InputError
        One line naming both files when the result is of another model (other joints,
        parameters or nominal values).
    """
    rec = _record(result)
    terms = rec.get("terms") or [n for n in result.parameters if is_term(n)]
    what = f"{result_path} was solved on {result.model or rec.get('model') or 'another model'!r}"
    where = f"not on {model_path} ({model.name!r}"
    n = rec.get("n_joints")
    least = _joints_at_least(list(result.parameters) + list(terms))
    if (n is not None and n != model.n_joints) or (n is None and least > model.n_joints):
        joints = f"{n} joints" if n is not None else f"at least {least} joints"
        raise InputError(f"{what} ({joints}), {where}, {model.n_joints} joints): give the "
                         "model it was solved on")
    bad = [t for t in terms if not _term_fits(t, model.n_joints)]
    if bad:
        raise InputError(f"{what}, {where}): its term {bad[0]!r} does not fit this model")
    m = model.with_terms([t for t in terms if t not in model.terms], identify=False) \
        if terms else model
    names = set(m.parameter_names)
    foreign = [k for k in result.parameters if k not in names]
    if foreign:
        raise InputError(f"{what}, {where}): its parameter {foreign[0]!r} is not in "
                         f"{model_path}")
    nominal = dict(zip(m.parameter_names, m.nominal_vector()))
    for k, p in result.parameters.items():
        if p.get("nominal") is not None and abs(p["nominal"] - nominal[k]) > 1e-6:
            raise InputError(f"{what}, {where}): {k} has the nominal {p['nominal']:.6g} there "
                             f"and {nominal[k]:.6g} here (give the nominal model, not a "
                             "calibrated one)")
    return m.with_identified([k for k in m.parameter_names if k in result.parameters])


def _joints_at_least(names) -> int:
    """The fewest joints a chain with these parameter names has (the tool's index is n+1)."""
    import re

    from ..kinematics.model import parse_term

    least = 0
    for name in names:
        m = re.fullmatch(r"(theta|d|a|alpha|beta)(\d+)", name)
        t = parse_term(name) if m is None else None
        least = max(least, int(m.group(2)) - 1 if m else t[0] if t else 0)
    return least


def _term_fits(name: str, n_joints: int) -> bool:
    from ..kinematics.model import term_problem

    return term_problem(name, n_joints) is None


def check_campaign(result, campaign, result_path, data_path) -> None:
    """An InputError (naming both files) unless `campaign` is the one `result` was solved on.

    With the fingerprint recorded, the rows must be the same; for older results the groups
    and the row count must agree.
    """
    rec = _record(result)
    what = f"{data_path} is not the campaign {result_path} was solved on"
    sha = rec.get("campaign_sha256")
    if sha is not None:
        if sha != campaign_fingerprint(campaign):
            n = rec.get("campaign_rows")
            raise InputError(f"{what} ({campaign.n_rows} rows against {n}, or other values): "
                             "give the campaign of the solve")
        return
    groups = set(map(str, campaign.group[np.isin(campaign.kind, ("point", "contact"))]))
    missing = sorted(set(result.spheres) - groups) + sorted(groups - set(result.spheres))
    n = result.residuals.get("rows_used", 0) + result.residuals.get("rows_rejected", 0)
    if missing or (n and n != campaign.n_rows):
        why = f"group {missing[0]!r}" if missing else f"{campaign.n_rows} rows against {n}"
        raise InputError(f"{what} ({why}): give the campaign of the solve")


def check_truth(model, truth, model_path, truth_path) -> None:
    """An InputError unless `truth` (a :class:`symcal.sim.truth.Truth`) is of `model`."""
    names = set(model.parameter_names)
    foreign = [k for k in truth.deviations if k not in names]
    if foreign or (truth.model_name and model.name and truth.model_name != model.name
                   and truth.model_name.split(" (")[0] != model.name.split(" (")[0]):
        why = (f"its deviation {foreign[0]!r} is not a parameter of it" if foreign else
               f"it is of {truth.model_name!r}")
        raise InputError(f"{truth_path} is not a truth of {model_path} ({model.name!r}): {why}")


def truth_campaign_record(model, campaign, path, sha256) -> dict:
    """What a truth is the truth of: ``{path, sha256, fingerprint, rows, model, parameters}``
    (the campaign file as written, its rows' :func:`campaign_fingerprint`, the model's name and
    parameter names as :func:`solved_on` records them), for :func:`check_truth_campaign`."""
    return {"path": str(path), "sha256": sha256, "fingerprint": campaign_fingerprint(campaign),
            "rows": int(campaign.n_rows), "model": model.name,
            "parameters": list(model.parameter_names)}


def check_truth_campaign(result, truth, result_path, truth_path) -> None:
    """An InputError (naming both files) unless `truth` is the truth of the campaign `result`
    was solved on: the rows' fingerprint, or the file's SHA-256, the same. A truth or a result
    written before either was recorded cannot be checked and passes."""
    rec = truth.campaign or {}
    data = (result.provenance.get("files") or {}).get("data") or {}
    same = [a == b for a, b in ((rec.get("fingerprint"), _record(result).get("campaign_sha256")),
                                (rec.get("sha256"), data.get("sha256"))) if a and b]
    if same and not any(same):
        solved = data.get("path") or "the campaign"
        other = rec.get("path") or "another"
        if Path(str(other)).name == Path(str(solved)).name:
            other = f"another file called {other}: another simulation's"
        raise InputError(f"truth {truth_path} is not the truth of {solved}, which {result_path} "
                         f"was solved on (it is the truth of {other}): give the truth of that "
                         "campaign")


def calibration_record(model, source) -> dict:
    """What an evaluation judged: ``{model, source, values}`` (every parameter value of the
    evaluated model [mm, deg], by name), for :func:`check_evaluation`."""
    return {"model": model.name, "source": str(source),
            "values": dict(zip(model.parameter_names, map(float, model.nominal_vector())))}


def check_evaluation(result, evaluation: dict, result_path, eval_path) -> None:
    """An InputError unless the evaluation JSON `evaluation` (``symcal evaluate --json``)
    judged the calibration of `result`: every identified value of the result equal to the
    evaluated model's (to 1e-6 relative)."""
    rec = evaluation.get("calibration")
    values = rec.get("values") if isinstance(rec, dict) else None
    if not isinstance(values, dict):
        raise InputError(f"{eval_path} does not say which model it judged (written by an older "
                         f"symcal): run symcal evaluate again with {result_path}'s model")
    for k, p in result.parameters.items():
        v = values.get(k)
        if not isinstance(v, (int, float)) or abs(v - p["identified"]) > 1e-6 * max(1.0, abs(v)):
            shown = "absent" if not isinstance(v, (int, float)) else f"{v:.6g}"
            raise InputError(f"{eval_path} judged another calibration than {result_path} "
                             f"({rec.get('source')}: {k} {shown}, the result {p['identified']:.6g}"
                             "): give the evaluation of this result's model")
