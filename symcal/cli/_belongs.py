"""The command line's side of "one result, one model, one campaign": the records the
commands write (a truth's campaign, a verify's result, a plan's model) and the checks of
them (:mod:`symcal.fit.belongs` holds the result's own)."""

from __future__ import annotations

from ..errors import InputError


def write_truth(truth, truth_path, campaign_path, model) -> None:
    """Write the truth JSON with the record of the campaign just written to `campaign_path`
    (read back as written, so that its fingerprint is the one a solve of it records; its path
    relative to the truth's folder, so that the same simulation gives the same bytes)."""
    import os
    from dataclasses import replace

    from .._io import file_sha256, staged
    from ..fit.belongs import truth_campaign_record
    from ..measurements.campaign_csv import campaign_from_csv
    from ..sim.truth import truth_to_json

    written = campaign_from_csv(staged(campaign_path), model.n_joints)
    where = os.path.relpath(os.path.abspath(campaign_path),
                            os.path.dirname(os.path.abspath(truth_path)))
    rec = truth_campaign_record(model, written, where, file_sha256(campaign_path))
    truth_to_json(replace(truth, campaign=rec), truth_path)


def result_record(path, sha256=None) -> dict:
    """Which result a verification verified: ``{path, sha256}`` (of the result file)."""
    from .._io import file_sha256

    return {"path": str(path), "sha256": sha256 or file_sha256(path)}


def check_verify(verify: dict, result_path, verify_path) -> None:
    """An InputError (naming both files) unless the verify JSON verified `result_path`; a
    verify JSON of an older symcal (no record) passes with a warning."""
    from .._io import file_sha256
    from ._common import _warn

    rec = verify.get("result")
    if not isinstance(rec, dict) or not rec.get("sha256"):
        _warn(f"{verify_path} does not say which result it verified (written by an older "
              f"symcal, or from readings without --result): shown as {result_path}'s")
        return
    if rec["sha256"] != file_sha256(result_path):
        raise InputError(f"{verify_path} verified another result ({rec.get('path')}) than "
                         f"{result_path}: give the verify JSON of this result")


def plan_record(model, kind: str) -> dict:
    """What a plan was made for: ``{model, n_joints, parameters, kind}``."""
    return {"model": model.name, "n_joints": int(model.n_joints),
            "parameters": list(model.parameter_names), "kind": kind}


def result_kinds(result) -> list:
    """The kinds of rows a result was solved on, of camera, contact and tracker."""
    res = result.residuals or {}
    return [k for k, there in (("camera", res.get("point_rms_mm") is not None),
                               ("contact", res.get("contact_rms_mm") is not None),
                               ("tracker", bool(result.instruments))) if there]


def check_plan(plan: dict, result, result_path, plan_path) -> None:
    """An InputError (naming both files) unless the plan report is of the result's model
    (name, joints, parameters) and of its campaign kind; an older plan report passes."""
    rec = plan.get("made_for")
    if not isinstance(rec, dict):
        return
    solved = (result.solver or {}).get("solved_on") or {}
    name = solved.get("model") or result.model or ""
    what = f"{plan_path} is a plan for another robot or campaign than {result_path}'s"
    base = (lambda n: str(n).split(" (")[0])
    if name and rec.get("model") and base(name) != base(rec["model"]):
        raise InputError(f"{what} (it plans {rec['model']!r}, the result is of {name!r})")
    n = solved.get("n_joints")
    if n is not None and rec.get("n_joints") is not None and n != rec["n_joints"]:
        raise InputError(f"{what} ({rec['n_joints']} joints, the result's model {n})")
    from ..kinematics.model import is_term

    names = set(rec.get("parameters") or ())
    foreign = [k for k in result.parameters if names and k not in names and not is_term(k)]
    if foreign:
        raise InputError(f"{what} (the result's parameter {foreign[0]!r} is not in the plan's "
                         "model)")
    kinds = result_kinds(result)
    if rec.get("kind") and kinds and rec["kind"] not in kinds:
        raise InputError(f"{what} (a {rec['kind']} plan, the result is of {' and '.join(kinds)} "
                         "rows)")


def check_urdf_of(calibrated, nominal, model_path, urdf_path) -> None:
    """An InputError (naming both files) unless `calibrated` is a calibration of the chain
    `nominal` imported from `urdf_path`: the robot's name the same (as ``urdf import`` names
    it, ``STEM (BASE -> TIP)``; a model named otherwise is not judged by its name), and every
    parameter the calibration did not identify at the URDF's value (a solve leaves them at
    their nominal to the written digits, 1e-6 mm or deg)."""
    import re

    def stem(name):
        m = re.fullmatch(r"(.+?) \([^()]+ -> [^()]+\)( \(calibrated\))?", str(name))
        return m.group(1) if m else None

    what = f"{model_path} is not a calibration of {urdf_path}"
    mine, theirs = stem(calibrated.name), stem(nominal.name)
    if mine and theirs and mine != theirs:
        raise InputError(f"{what} (it was imported from {mine!r}, not {theirs!r}): export into "
                         "the URDF the model was imported from")
    if not calibrated.identified:
        return
    ident = set(calibrated.identified)
    for n in nominal.parameter_names:
        d = calibrated.value(n) - nominal.value(n)
        d = (d + 180.0) % 360.0 - 180.0 if nominal.is_angle(n) else d
        if n not in ident and abs(d) > 1e-6:
            unit = "deg" if nominal.is_angle(n) else "mm"
            raise InputError(f"{what}: {n}, which the calibration holds at its nominal, is "
                             f"{calibrated.value(n):.6g} {unit} there and {nominal.value(n):.6g} "
                             "in the URDF: export into the URDF the model was imported from")


#: ``simulate``'s options a ``--from-plan`` plan decides, with their defaults without one.
PLAN_DECIDES = {"kind": "camera", "spheres": 4, "poses_per_sphere": 50, "standoffs": "150,200",
                "pairs": 10, "branches": "random", "spacing": 50.0}


def plan_decides(args) -> None:
    """``simulate --from-plan``: an InputError naming the options the plan decides (its rows'
    kind, spheres, poses, stand-offs, pairs, spacings) when they are given; else their
    defaults (the options parse to None, so that a given one is told from a default)."""
    given = [k for k in PLAN_DECIDES if getattr(args, k, None) is not None]
    if args.from_plan and given:
        flags = ", ".join("--" + k.replace("_", "-") for k in given)
        raise InputError(f"--from-plan {args.from_plan}: the plan decides {flags} (its rows "
                         "are measured as planned); drop " + ("it" if len(given) == 1 else "them"))
    for k, v in PLAN_DECIDES.items():
        if getattr(args, k, None) is None:
            setattr(args, k, v)
