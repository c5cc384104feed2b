"""Result assembly: from a converged decision vector to a :class:`Result`.

The deviations and their standard deviations (in file units), which
parameters a bound holds rather than the data, the residual statistics in
mm, the warnings and the verdict with its reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.model import RobotModel
from ..measurements import checks
from . import information
from .belongs import solved_on
from .options import AT_BOUND_RTOL
from .result import Result
from .tracker_result import tracker_part, with_tracker
from .verdict import verdict_of

__all__ = ["SolveRun", "assemble_result"]


@dataclass
class SolveRun:
    """How a solve went: what the result reports besides the numbers."""

    stats: dict
    solve_time: float
    iterations: int
    rounds: int
    floor_contact: float
    sigma_contact_shown: float | None
    prior_info: dict | None
    build_time: float
    dropped: tuple = ()


def _bounds_held(problem, names, J_file, dev, lo, hi, options, rss, m_used):
    """``(at_bound, bound-free figures or None)``.

    A parameter is at a bound when the bound, not the data, holds it: within
    AT_BOUND_RTOL of the range, or within 5% of the range and closer than 3
    of its bound-free standard deviations (an interior-point iterate stops
    short of an active bound along a flat direction).
    """
    nid = problem.nid
    nuisance = np.ones(problem.nx - nid, bool)
    dist = np.minimum(dev - lo, hi - dev)
    width = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    if not options.bounded:
        return np.zeros(nid, bool), None
    free_fig = information.solve_figures(J_file, list(names),
                                         np.concatenate([np.ones(nid, bool), nuisance]),
                                         nid, rss, m_used)
    std_free = np.array([np.inf if free_fig["std"][n] is None else free_fig["std"][n]
                         for n in names])
    at_bound = (dist < AT_BOUND_RTOL * width) | ((dist < 0.05 * width) & (dist < 3 * std_free))
    return at_bound, free_fig


#: A bound holds a parameter against the data when the data put it more than this many
#: of its bound-free standard deviations beyond the bound (far past noise: 5 std is
#: one chance in 3.5 million for a bound that the truth respects).
AGAINST_DATA_STD = 5.0


def _held_against_data(problem, names, J, r, dev, lo, hi, at_bound, std_free) -> list:
    """Sentences for each parameter a bound holds far from where the data put it: the
    linearised bound-free estimate ``dev + step`` (one Gauss-Newton step from the solution,
    every unknown free) lies more than AGAINST_DATA_STD bound-free std beyond the bound.
    Each names the likely unit mistake: a bound in metres (radians) that mm (deg) would
    have respected."""
    if not at_bound.any():
        return []
    step = np.linalg.lstsq(J, -r, rcond=None)[0][: problem.nid] * problem.x_to_file
    out = []
    for k in np.flatnonzero(at_bound):
        free, sd = dev[k] + step[k], std_free[k]
        beyond = max(lo[k] - free, free - hi[k])
        if not (np.isfinite(sd) and sd > 0 and beyond > AGAINST_DATA_STD * sd):
            continue
        name, unit = names[k], problem.model.unit(names[k])
        angle = unit == "deg"
        scale, other, reads = ((np.pi / 180.0, "radians", "degrees") if angle else
                               (1e-3, "metres", "mm"))
        # the library's default half-widths, not the model's: those may be the slip
        typical = RobotModel.default_bounds[1 if angle else 0]
        read_as = lo[k] / scale <= free <= hi[k] / scale and \
            max(abs(lo[k]), abs(hi[k])) / scale <= 10 * typical  # a plausible bound then
        hint = (f"a bound in {other}? symcal reads bounds in {reads}" if read_as else
                "the bound or the model is wrong")
        out.append(f"the bound {name} {lo[k]:g}:{hi[k]:g} {unit} holds {name} "
                   f"{beyond / sd:.0f} std from where the data put it ({free:+.4g} {unit}): "
                   f"{hint}")
    return out


def _residual_stats(res_w, kept, keep, lay, options) -> dict:
    """Residual statistics, in mm: point rows per coordinate (x, y); contact rows
    the 3-D distance to the socket centre (MUKCa's "consistency")."""
    campaign = lay.campaign
    residuals = {}
    for kind in ("point", "distance", "contact", "spacing"):
        r = lay.to_mm(kind, res_w[kind], options)
        k = kept[kind]
        sq = np.sum(r ** 2, axis=1) if kind == "contact" else (
            np.mean(r ** 2, axis=1) if r.ndim == 2 else r ** 2)
        residuals[f"{kind}_rms_mm"] = float(np.sqrt(np.mean(sq[k]))) if k.any() else None
    residuals.update({
        "rows_used": int(keep.sum()),
        "rows_rejected": int((~keep).sum()),
        "rejected_lines": sorted(int(campaign.line[i]) for i in np.flatnonzero(~keep)),
    })
    return residuals


def _scale_warning(model, names, has_contact: bool, bounded: bool) -> str:
    lengths = sorted((n for n in names if not model.is_angle(n)),
                     key=lambda n: -abs(model.value(n)))[:2]
    kind = "contact" if has_contact else "point"
    return (f"no distance or spacing constraint: the global length scale "
            f"(mainly {' and '.join(lengths)}) is not identifiable from {kind} "
            "constraints alone; the lengths are held only by the bounds"
            + (" and the prior" if model.prior else "") if bounded else
            "no distance constraint and no bounds: the length scale is free and "
            "the solution can collapse towards zero length (the paper's Fig. 8)")


def _parameters(model, names, dev, ana, lo, hi, at_bound) -> dict:
    parameters = {}
    for k, name in enumerate(names):
        nominal = model.value(name)
        parameters[name] = {
            "nominal": nominal,
            "identified": nominal + float(dev[k]),
            "deviation": float(dev[k]),
            "std": ana["std"].get(name),
            "lower": float(lo[k]) if np.isfinite(lo[k]) else None,
            "upper": float(hi[k]) if np.isfinite(hi[k]) else None,
            "at_bound": bool(at_bound[k]),
            "unit": model.unit(name),
        }
    return parameters


def _solver_info(run: SolveRun, options, compiled: bool) -> dict:
    return {"iterations": run.iterations, "rounds": run.rounds, "build_time_s": run.build_time,
            "solve_time_s": run.solve_time, "bounded": options.bounded,
            "hessian": options.hessian, "compiled": compiled,
            "sigma_point_mm": options.sigma_point,
            "sigma_distance_mm": options.sigma_distance_value,
            "sigma_contact_mm": options.sigma_contact,
            "sigma_contact_floor_mm": run.floor_contact,
            "sigma_contact_estimated": run.sigma_contact_shown is not None,
            "sigma_contact_data_mm": run.sigma_contact_shown,
            "prior": run.prior_info,
            "sigma_spacing_mm": options.sigma_spacing,
            "max_sigma_factor": options.max_sigma_factor}


def _fit_warnings(ana, free_fig, has_scale, model, names, lay, options, held, at_bound) -> list:
    """The fit's warnings: rank (of every parameter, bounds ignored), scale, and bounds
    (those that decide a parameter, and those held against the data). Records the bound-free
    rank in `ana`."""
    warnings = list(ana["warnings"])
    if free_fig is not None and free_fig["rank"] < free_fig["n_parameters"]:
        warnings = list(free_fig["warnings"]) + warnings
        ana["rank_all_parameters"] = free_fig["rank"]
        ana["unidentifiable"] = free_fig["unidentifiable"]
    if not has_scale:
        warnings.insert(0, _scale_warning(model, names, len(lay.contact_rows) > 0,
                                          options.bounded))
    against = {h.split()[2] for h in held}  # "the bound NAME ..."
    loose = [n for n, b in zip(names, at_bound) if b and n not in against]
    if loose:
        warnings.append("parameters at a bound (not identified by the data; the bound "
                        "decides): " + ", ".join(loose))
    return warnings + [f"{h}" for h in held]


def assemble_result(problem, names, x, data, keep, options, run: SolveRun, whiten=None) -> Result:
    """The :class:`Result` of the solve that ended at decision vector `x`.

    `whiten`, given, maps ``(J, r)`` (the stacked whitened residuals) to the Jacobian
    and residuals the covariance and the sigma factor come from (a generalised fit:
    :mod:`symcal.fit.correlated`); the residual statistics stay in mm per row.
    """
    model, lay = problem.model, problem.layout
    c, nid, stats = lay.campaign, problem.nid, run.stats
    dev = x[:nid] * problem.x_to_file
    lo, hi = model.bounds() if options.bounded else (np.full(nid, -np.inf), np.full(nid, np.inf))
    res_w, J = problem.evaluate(x, data)
    tracker = tracker_part(lay.tracker, x, data, J, res_w, keep, options) \
        if lay.tracker.groups else None
    rss = float(sum(np.sum(v ** 2) for v in res_w.values()))
    if whiten is not None:
        J, r = whiten(J, lay.stack(res_w))
        rss = float(r @ r)
    # Covariance needs the Jacobian in file units (per mm, per deg).
    J_file = J.copy()
    J_file[:, :nid] /= problem.x_to_file
    kept = lay.kept(keep)
    m_used = lay.n_used(keep)
    at_bound, free_fig = _bounds_held(problem, names, J_file, dev, lo, hi, options, rss, m_used)
    std_free = np.array([np.nan if free_fig is None or free_fig["std"][n] is None
                         else free_fig["std"][n] for n in names])
    held = _held_against_data(problem, names, J, lay.stack(res_w), dev, lo, hi, at_bound,
                              std_free)
    nuisance = np.ones(problem.nx - nid, bool)
    ana = information.solve_figures(J_file, list(names), np.concatenate([~at_bound, nuisance]),
                                    n_identified=nid, rss=rss, n_used=m_used)
    has_scale = bool(kept["distance"].any() or kept["spacing"].any() or tracker)
    warnings = _fit_warnings(ana, free_fig, has_scale, model, names, lay, options, held,
                             at_bound)
    parameters = _parameters(model, names, dev, ana, lo, hi, at_bound)
    success = bool(stats["success"])
    if not success:
        warnings.insert(0, f"IPOPT did not converge ({stats['return_status']}): these "
                        "values are not a calibration")
    warnings += checks.campaign_warnings(model, c)
    hints = checks.likely_unit_mistakes(model, c)
    covariance = ana["covariance"]
    if hints:  # std of a campaign read in the wrong units would mislead: none at all
        for entry in parameters.values():
            entry["std"] = None
        covariance = {}
        warnings.append("standard deviations not reported: the campaign's numbers look like "
                        "a unit or column mistake (" + "; ".join(hints) + ")")
    hints = hints or held  # a bound against the data: never 'calibrated', the cause named
    whole = free_fig if free_fig is not None else ana
    shown = run.sigma_contact_shown
    residuals = _residual_stats(res_w, kept, keep, lay, options)
    verdict, reason = verdict_of(
        success=success, status=str(stats["return_status"]), rank=whole["rank"],
        n_free=whole["n_parameters"],
        unidentifiable=information.describe_null(whole["unidentifiable"]),
        has_scale=has_scale, bounded=options.bounded,
        sigma_factor=ana["sigma_posterior"], max_sigma_factor=options.max_sigma_factor,
        n_at_bound=int(at_bound.sum()), n_identified=nid, hints=hints,
        contact_sigma=((options.sigma_contact, options.max_sigma_contact, shown)
                       if shown is not None else None),
        rms={**{k: residuals[f"{k}_rms_mm"] for k in ("point", "distance", "contact")},
             **({"tracker": tracker["residuals"]["tracker_rms_mm"]} if tracker else {})})
    centres = data["C0"] + x[nid:nid + 3 * len(lay.groups)].reshape(-1, 3)
    solver = {**_solver_info(run, options, problem.rows.compiled), "solved_on": solved_on(model, c)}
    solver["sigma_contact_estimated"] &= verdict != "not measured"  # no scatter to estimate
    result = Result(
        success=success, status=str(stats["return_status"]), verdict=verdict,
        verdict_reason=reason, parameters=parameters,
        spheres={g: centres[k].tolist() for k, g in enumerate(lay.groups)},
        residuals=residuals,
        analysis={k: v for k, v in ana.items() if k not in ("std", "warnings", "covariance")},
        covariance=covariance, warnings=list(dict.fromkeys(warnings)),
        solver=solver, model=model.name, campaign=c.source, x=x.tolist())
    return with_tracker(result, tracker, run.dropped, options) if tracker else result
