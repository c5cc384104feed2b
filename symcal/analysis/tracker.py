"""Identifiability of a tracker campaign: the stations and targets eliminated (Schur).

:func:`analyze_tracker` gives what :func:`symcal.analysis.identifiability.analyze_campaign`
gives for the other kinds, and measures what these rows cannot see: the
parameters of :func:`symcal.fit.tracker.absorbed_parameters` (the base's
``theta1, d1``, the last joint's and the tool's) whose columns vanish once
the stations' frames and the targets' offsets are eliminated.
"""

from __future__ import annotations

import numpy as np

from ..fit.information import (RANK_RTOL, WEAK_RTOL, decompose, eliminate_nuisance,
                               null_directions, observability_indices, weak_directions)
from ..fit.options import SolveOptions
from ..fit.identify import Identification
from ..fit.tracker import (ABSORBED_RTOL, absorbed_parameters, tracker_jacobian as _jacobian,
                           vanishing_columns)
from ..kinematics.model import KINDS as MDH_KINDS
from .base import base_parameters

__all__ = ["analyze_tracker", "ABSORBED_RTOL"]


def _absorbed(model, campaign) -> dict:
    """``{name: "station" | "target"}``: the absorbed parameters these rows do not see
    (measured: their columns vanish after the elimination): the structural ones and the
    identified ones, the last joint's and the tool's labelled "target"."""
    names = list(dict.fromkeys(absorbed_parameters(model) + list(model.identified)))
    n = model.n_joints
    target = {f"{k}{i}" for i in (n, n + 1) for k in MDH_KINDS}
    return {k: ("target" if k in target else "station")
            for k in vanishing_columns(model, campaign, names)}


def _note(model, campaign, absorbed) -> str:
    n = model.n_joints
    by_station = [k for k, v in absorbed.items() if v == "station"]
    by_target = [k for k, v in absorbed.items() if v == "target"]
    pose = bool(np.any(campaign.kind == "tracker_pose"))
    parts = []
    if by_station:
        parts.append("each station's frame absorbs the robot's base transform and "
                     + ", ".join(by_station))
    if by_target:
        parts.append(("each pose target's frame on the flange" if pose else
                      "each position target's offset on the flange") + " absorbs "
                     + ", ".join(by_target) + f": of joint {n} only its axis is seen, through "
                     "the joints before it" + ("" if pose else
                                               f" (a point target has no orientation: "
                                               f"joint {n}'s zero offset is not seen)"))
    return ("note: " + "; ".join(parts) + ".") if parts else ""


def _tracker_options(st, result) -> SolveOptions:
    """The instrument's sigmas the analysis weighs tracker rows by: each given one, else the
    solve's (when a result is given), else SolveOptions' defaults."""
    used = result.solver if result is not None else {}
    out = {}
    for name, key in (("sigma_tracker", "sigma_tracker_mm"), ("tracker_ppm", "tracker_ppm"),
                      ("sigma_tracker_angle", "sigma_tracker_angle_deg")):
        v = getattr(st, name, None) if st is not None else None
        v = used.get(key) if v is None else v
        if v is not None:
            out[name] = float(v)
    return SolveOptions(**out)


def analyze_tracker(model, campaign, result=None, settings=None) -> dict:
    """The analysis of a tracker campaign (the keys of ``analyze_campaign``, and
    ``absorbed``)."""
    from .identifiability import _covariance_figures, _tool_uncertainty, describe_direction

    st = settings
    options = _tracker_options(st, result)
    ident = Identification(model, campaign)
    tl = ident.layout.tracker
    names, nid = list(ident.names), ident.nid
    J, dev = _jacobian(ident, result, options)
    Jr = eliminate_nuisance(J, nid)
    ranges = np.array([st.angle_range if ident.model.is_angle(n) else st.length_range
                       for n in names])
    dec = decompose(Jr, mode=st.scaling, ranges=ranges)
    unident, weak = null_directions(dec, names), weak_directions(dec, names)
    for d in unident + weak:
        d["meaning"] = describe_direction(d["direction"], ident.model, d["not_seen"])
    free = np.ones(nid, bool)
    std_scale = 1.0 if result is None else float(result.analysis.get("std_scale") or 1.0)
    std, corr, fnames, pairs, cov, fdec = _covariance_figures(Jr, names, free, std_scale)
    absorbed = _absorbed(model, campaign)
    from ..fit.tracker_result import frames_not_fixed
    frames = frames_not_fixed(tl, J)
    note = _note(model, campaign, absorbed)
    if frames:
        note = (note + "\n" if note else "") + "not fixed: " + "; ".join(frames) + \
            " (the parameters' figures above assume it is)."
    return {
        "n_parameters": nid, "rank": dec.rank, "condition_number": dec.cond,
        "singular_values": [float(v) for v in dec.s], "unidentifiable": unident, "weak": weak,
        "base_parameters": base_parameters(Jr, names),
        "observability": observability_indices(dec.s, J.shape[0]), "std": std,
        "correlation": {"names": fnames,
                        "matrix": np.where(np.isfinite(corr), corr, None).tolist()},
        "correlated_pairs": pairs,
        "tool_position_std": _tool_uncertainty(ident.model, ident.chain, names, dev, free, cov,
                                               fdec, st),
        "at_bound_excluded": [], "absorbed": absorbed, "not_identified": ident.dropped,
        "tool_note": note, "frames_not_fixed": frames,
        "settings": {"sigma_mm": options.sigma_tracker, "tracker_ppm": options.tracker_ppm,
                     "sigma_angle_deg": options.sigma_tracker_angle, "std_scale": std_scale,
                     "rows_left_out": 0,
                     "has_contact": bool(np.any(campaign.kind == "contact")), "scaling": st.scaling,
                     "rank_rtol": RANK_RTOL, "weak_rtol": WEAK_RTOL,
                     "evaluated_at": "result" if result else "nominal",
                     "stations": list(tl.stations), "targets": list(tl.targets),
                     "rows": int(campaign.n_rows), "residuals": int(J.shape[0])},
    }
