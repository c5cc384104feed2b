"""What the report says, computed from a result and the files beside it (no HTML here).

Every quantity is recomputed from the inputs, not copied from a log: the
residuals per group from forward kinematics on the calibrated model, the
correlations from the result's covariance, the predicted tool-position std
over the workspace from that covariance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.identifiability import CORRELATED  # |rho| of a named pair: analyze's own
from ..errors import InputError

__all__ = ["NEXT_STEP", "next_step", "check_result_matches", "residual_groups", "rejected_lines",
           "correlations", "workspace_std", "file_checks", "CORRELATED"]

#: What to do next, per verdict.
NEXT_STEP = {
    "calibrated": "Use the calibrated model: export it (symcal urdf export, or the TOML of "
                  "--model-out) and check it on rows the fit never saw (symcal evaluate, "
                  "symcal verify).",
    "poor fit": "Do not use this model. The residuals are larger than the sigmas allow: check "
                "the units the reason names (joint angles in degrees, lengths in mm), look at "
                "the rejected rows below, or state a larger --sigma if the measurements are "
                "really that noisy.",
    "not identifiable": "Do not use this model. The data cannot separate the directions listed "
                        "under Identifiability: add poses, spheres or gauge distances where "
                        "symcal analyze shows them weak (symcal plan chooses them), or fix the "
                        "parameters the campaign cannot see.",
    "not measured": "Do not use this model: nothing was measured. The residuals are far below "
                    "any physical noise, so the x, y, z are a plan's placeholders or values "
                    "computed from a model. Measure the rows (or simulate them with noise: "
                    "symcal simulate --from-plan), then solve again.",
    "not converged": "Do not use this model. IPOPT stopped before a solution (its status is "
                     "below): check the data for gross errors, then solve again.",
}


def next_step(result) -> str:
    """:data:`NEXT_STEP` of the result's verdict; ``urdf export`` only for a model imported
    from a URDF (its name records the chain, ``NAME (BASE -> TIP)``): a built-in model
    such as the TX60 has no URDF to write into."""
    text = NEXT_STEP.get(result.verdict, "")
    if result.verdict == "calibrated" and " -> " not in str(result.model or ""):
        text = ("Use the calibrated model: the TOML of --model-out (symcal compensate turns "
                "targets into commands for a controller that knows only the nominal model), "
                "and check it on rows the fit never saw (symcal evaluate, symcal verify).")
    return text



def check_result_matches(result, model, result_path) -> None:
    """An InputError unless `result` was solved on `model` (its joints, parameters and
    nominals, joint-error terms aside): :func:`symcal.fit.belongs.model_of_result`."""
    from ..fit.belongs import model_of_result

    model_of_result(result, model, result_path, model.source)


def residual_groups(model, result, campaign) -> tuple:
    """``(groups, label)``: per sphere or socket, |residual| [mm] of the used and rejected rows.

    Point rows: the lateral (x, y) distance of the identified sphere centre from the
    measured one, in the camera frame. Contact rows: the distance of the ball centre
    from the identified socket centre.
    """
    from ..kinematics.chain import Chain

    cal = model.with_deviations(result.deviations())
    T = Chain(cal).tool_pose(campaign.q)
    rejected = set(int(v) for v in result.residuals.get("rejected_lines", []) or [])
    groups, kinds = [], set()
    for kind in ("point", "contact"):
        for g in dict.fromkeys(campaign.group[campaign.kind == kind]):
            if g not in result.spheres:
                continue
            rows = np.flatnonzero((campaign.kind == kind) & (campaign.group == g))
            c = np.asarray(result.spheres[g], float)
            if kind == "point":
                p = np.einsum("nji,nj->ni", T[rows, :3, :3], c - T[rows, :3, 3])
                e = np.linalg.norm(p[:, :2] - campaign.xyz[rows, :2], axis=1)
            else:
                e = np.linalg.norm(T[rows, :3, 3] - c, axis=1)
            bad = np.isin(campaign.line[rows], list(rejected))
            groups.append((str(g), e[~bad], e[bad]))
            kinds.add(kind)
    for kind, name, e, bad in _length_residuals(T, result, campaign, rejected):
        groups.append((name, e[~bad], e[bad]))
        kinds.add(kind)
    label = " / ".join({"point": "point rows: lateral |r|",
                        "contact": "contact rows: |ball - socket centre|",
                        "distance": "gauge pairs: |length error|",
                        "spacing": "spacings: |length error|"}[k]
                       for k in ("point", "contact", "distance", "spacing") if k in kinds)
    return groups, label or "|residual|"


def _length_residuals(T, result, campaign, rejected) -> list:
    """``[(kind, name, |length error| [mm] per pair or spacing, rejected mask)]``: the gauge
    pairs (the two measured sphere positions in the base frame) and the socket spacings
    (the identified socket centres), one box each."""
    out = []
    rows = np.flatnonzero(campaign.kind == "distance")
    if len(rows):
        p = T[rows, :3, :3] @ campaign.xyz[rows][:, :, None]
        p = p[:, :, 0] + T[rows, :3, 3]
        e, bad = [], []
        for g in dict.fromkeys(campaign.group[rows]):
            k = np.flatnonzero(campaign.group[rows] == g)
            if len(k) == 2:
                e.append(abs(np.linalg.norm(p[k[0]] - p[k[1]]) - campaign.length[rows[k[0]]]))
                bad.append(bool(np.isin(campaign.line[rows[k]], list(rejected)).any()))
        if e:
            out.append(("distance", "gauge pairs", np.array(e), np.array(bad)))
    rows = np.flatnonzero(campaign.kind == "spacing")
    e, bad = [], []
    for i in rows:
        a, _, b = str(campaign.group[i]).partition("~")
        if a in result.spheres and b in result.spheres:
            d = np.linalg.norm(np.subtract(result.spheres[a], result.spheres[b]))
            e.append(abs(d - campaign.length[i]))
            bad.append(int(campaign.line[i]) in rejected)
    if e:
        out.append(("spacing", "spacings", np.array(e), np.array(bad)))
    return out


def rejected_lines(result, data_path) -> list:
    """``[(line number, text)]`` of the rows the solve rejected, read from the data file."""
    lines = sorted(int(v) for v in result.residuals.get("rejected_lines", []) or [])
    if not lines or data_path is None:
        return [(n, "") for n in lines]
    from .._io import staged  # inside a run, the campaign it is writing (symcal demo)

    text = staged(data_path).read_text(encoding="utf-8", errors="replace").splitlines()
    return [(n, text[n - 1] if 0 < n <= len(text) else "") for n in lines]


def correlations(result) -> dict | None:
    """``{names, matrix, pairs}`` from the result's covariance; None without one."""
    cov = result.covariance or {}
    names = list(cov.get("names") or [])
    if not names or cov.get("matrix") is None:
        return None
    C = np.array([[np.nan if v is None else v for v in row] for row in cov["matrix"]], float)
    if not np.all(np.isfinite(C)):
        return None
    d = np.sqrt(np.clip(np.diag(C), 1e-300, None))
    R = C / np.outer(d, d)
    pairs = [(names[i], names[j], float(R[i, j])) for i in range(len(names))
             for j in range(i + 1, len(names)) if abs(R[i, j]) > CORRELATED]
    pairs.sort(key=lambda p: -abs(p[2]))
    return {"names": names, "matrix": R, "pairs": pairs}


def workspace_std(model, result, n: int = 2000, seed: int = 0) -> dict | None:
    """Predicted std [mm] of the calibrated tool position at `n` random configurations.

    From the result's covariance (:func:`symcal.use.errormap.tool_position_std_from_covariance`);
    None when there is no finite covariance.
    """
    from ..kinematics.chain import Chain
    from ..use.errormap import tool_position_std_from_covariance

    cal = model.with_deviations(result.deviations())
    lim = np.asarray(model.limits, float)
    q = np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (n, model.n_joints))
    std = tool_position_std_from_covariance(model, cal, result.covariance, q)
    if not np.all(np.isfinite(std)):  # no covariance, or an unidentifiable entry in it
        return None
    xyz = Chain(cal).tool_pose(q)[:, :3, 3]
    return {"xyz": xyz, "std": std, "median": float(np.median(std)),
            "p95": float(np.percentile(std, 95)), "max": float(std.max()), "n": n}


def file_checks(result, given: dict) -> list:
    """``[(role, path, recorded sha256, now sha256, same)]`` for the files given to the report."""
    from .._io import file_sha256, staged

    recorded = (result.provenance or {}).get("files", {})
    out = []
    for role, path in given.items():
        if path is None or not staged(path).is_file():  # none, or a built-in model's name
            continue
        now = file_sha256(path)
        rec = (recorded.get(role) or {}).get("sha256")
        out.append((role, str(path), rec, now, None if rec is None or now is None else rec == now))
    return out
