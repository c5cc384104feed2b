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
from ..fit.tracker import absorbed_parameters
from .base import base_parameters

__all__ = ["analyze_tracker", "ABSORBED_RTOL"]

#: A column whose norm falls below this fraction of its own once the stations and
#: targets are eliminated is absorbed by them.
ABSORBED_RTOL = 1e-6


def _jacobian(ident, result, options):
    """``(J in file units, deviations [mm, deg])`` at the nominal model or at `result`."""
    from ..measurements.centres import initial_sphere_centres

    dev = np.zeros(ident.nid)
    if result is not None:
        dev = np.array([result.parameters.get(n, {}).get("deviation", 0.0) for n in ident.names])
    p_file = ident.model.with_deviations(dict(zip(ident.names, dev))).nominal_vector()
    c = ident.campaign
    start = ident.tracker_start(p_file=p_file)
    x = np.zeros(ident.nx)
    x[:ident.nid] = dev / ident.x_to_file
    # the start's kinematics already carry the deviations: evaluate at zero increments
    # of the stations and targets, with the identified deviations in d
    data = ident._data(c.xyz, np.ones(c.n_rows, bool), options,
                       initial_sphere_centres(ident.chain, c), T0=start)
    _, J = ident.evaluate(x, data)
    J = J.copy()
    J[:, :ident.nid] /= ident.x_to_file
    return J, dev


def _absorbed(model, campaign, options) -> dict:
    """``{name: "station" | "target"}``: the structurally absorbed parameters these rows
    do not see (measured: their columns vanish after the elimination)."""
    names = [n for n in absorbed_parameters(model)]
    ext = Identification(model.with_identified(names), campaign, compiled=False,
                         keep_absorbed=True)  # one Jacobian: the SX VM, no compile
    J, _ = _jacobian(ext, None, options)
    Jr = eliminate_nuisance(J, ext.nid)
    raw = np.linalg.norm(J[:, :ext.nid], axis=0)
    left = np.linalg.norm(Jr, axis=0)
    base = {"theta1", "d1", "a1", "d2"}
    return {n: ("station" if n in base else "target") for n, a, b in zip(ext.names, left, raw)
            if a <= ABSORBED_RTOL * max(b, 1e-300)}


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


def analyze_tracker(model, campaign, result=None, settings=None) -> dict:
    """The analysis of a tracker campaign (the keys of ``analyze_campaign``, and
    ``absorbed``)."""
    from .identifiability import _covariance_figures, _tool_uncertainty, describe_direction

    st = settings
    options = SolveOptions()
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
    absorbed = _absorbed(model, campaign, options)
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
