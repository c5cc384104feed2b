"""The prior's widths: as the model declares them, or chosen by the evidence.

:func:`evidence_loop` alternates MAP solves with MacKay's fixed-point update
of :mod:`symcal.fit.evidence` (one width for the lengths, one for the angles,
one per kind of joint-error term, and the contact sigma) until the widths
settle. Between two MAP solves the update is iterated to its fixed point on the
Gauss-Newton model of the last solve (:func:`symcal.fit.evidence.linear_fixed_point`),
so the loop needs a few MAP solves, not one per update.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import evidence

__all__ = ["declared_prior", "evidence_loop", "flat_evidence"]

def _unit(group: str) -> str:
    return {"length": "mm", "compliance": "deg/Nm"}.get(group, "deg")


def declared_prior(model, names) -> dict | None:
    """The prior as the model declares it (``--prior fixed``, or no loop ran)."""
    if not model.prior:
        return None
    sds = {n: float(model.prior[n]) for n in names if n in model.prior}
    return {"method": "fixed", "reason": "the sds declared in the model file",
            "sd": sds, "sigma_contact_mm": None}


def _kept_contact(lay, keep):
    """The kept contact residuals: a mask over the contact coordinates and their rows in J."""
    kept_c = np.repeat(keep[lay.contact_rows], 3)
    return kept_c, lay.row0["contact"] + np.flatnonzero(kept_c)


def flat_evidence(problem, x, data, keep, options) -> dict:
    """The log evidence of a solve whose model declares no prior (flat on every parameter).

    Up to the flat prior's constant, which every candidate of
    ``--nongeometric auto`` that adds proper-prior terms to the same model
    shares: so the geometric fit can be compared with them.
    """
    res, J = problem.evaluate(x, data)
    rss = float(sum(np.sum(v ** 2) for v in res.values()))
    contact = None
    if len(problem.layout.contact_rows):
        kept_c, rows_c = _kept_contact(problem.layout, keep)
        sigma = options.sigma_contact
        contact = (rows_c, res["contact"].ravel()[kept_c] * sigma, sigma)
    empty = evidence.PriorGroups((), (), ())
    step = evidence.evidence_step(J, x, rss, np.zeros(problem.nx), empty, problem.x_to_file, (),
                                  contact)
    return {"method": "none", "reason": "the model declares no prior (flat)",
            "log_evidence": step.log_evidence, "sigma_contact_mm": None}


def evidence_loop(problem, solver, pack, x, options, keep, bounds, groups, stats,
                  model_precision):
    """MAP solves under the prior scales (and contact sigma) the evidence chooses.

    Parameters
    ----------
    problem : Problem
    solver : casadi.Function
        The IPOPT solver of `problem`.
    pack : callable
        ``pack(options, precision) -> data`` (:meth:`Layout.pack` with the
        campaign's measurements and kept rows).
    x : ndarray
        The converged solve to start from.
    bounds : (lbx, ubx)
    groups : PriorGroups
    model_precision : ndarray
        The model's own prior precision, which stands if no solve converges.

    Returns
    -------
    ``(x, options, precision, info, stats, iterations)``. If a solve of the
    loop fails, the last solve that converged stands, with the widths it used
    (``info["converged"]`` False).
    """
    lay, (lbx, ubx) = problem.layout, bounds
    scales, sigma_c = list(groups.start), options.sigma_contact
    estimate = options.estimate_sigma_contact and len(lay.contact_rows) > 0
    kept_c, rows_c = _kept_contact(lay, keep)
    iterations, converged, history = 0, False, []
    used = (list(scales), sigma_c)
    for _ in range(evidence.MAX_ITER):
        precision = groups.precision(scales, problem.x_to_file, problem.nx)
        options = replace(options, sigma_contact=sigma_c)
        data = pack(options, precision)
        sol = solver(x0=x, p=data["P"], lbx=lbx, ubx=ubx)
        trial = solver.stats()
        iterations += int(trial.get("iter_count", 0))
        if not trial["success"]:
            break
        stats = trial
        x = np.asarray(sol["x"]).ravel()
        res, J = problem.evaluate(x, data)
        rss = float(sum(np.sum(v ** 2) for v in res.values()))
        contact = ((rows_c, res["contact"].ravel()[kept_c] * sigma_c, sigma_c)
                   if estimate else None)
        step = evidence.evidence_step(J, x, rss, precision, groups, problem.x_to_file, scales,
                                      contact)
        history.append(step.log_evidence)
        new_sigma = step.sigma_contact if (estimate and step.sigma_contact) else sigma_c
        change = max(abs(a / b - 1.0) for a, b in zip([*step.scales, new_sigma],
                                                      [*scales, sigma_c]))
        gamma, used = step.gamma, (list(scales), sigma_c)
        if change < evidence.RTOL:
            converged = True
            break
        # The fixed point of the linearised residuals, from the update just made:
        # the next MAP solve starts there (a few MAP solves instead of one per update).
        scales, sigma_c = evidence.linear_fixed_point(
            J, lay.stack(res), x, groups, problem.x_to_file, step.scales,
            (rows_c, sigma_c) if estimate else None)
        if not estimate:
            sigma_c = new_sigma
    scales, sigma_c = used  # what the last converged solve used
    options = replace(options, sigma_contact=sigma_c)
    collapsed = _collapsed(groups, scales, gamma) if history else {}
    if collapsed:
        held = _hold(problem, solver, pack, x, options, bounds, groups, scales, collapsed,
                     (rows_c, kept_c) if estimate else None)
        if held is not None:
            x, scales, stats, it, history[-1:] = held
            iterations += it
    precision = groups.precision(scales, problem.x_to_file, problem.nx)
    if not history:  # not even the first solve converged: the model's own prior stands
        precision = model_precision
    info = _loop_info(groups, scales, gamma if history else None, history, converged,
                      sigma_c if estimate else None, collapsed)
    return x, options, precision, info, stats, iterations


def _loop_info(groups, scales, gamma, history, converged, sigma_c, collapsed) -> dict:
    """``solver.prior`` of an evidence loop."""
    return {"method": "evidence",
            "reason": "the widths that make this fit's own data most probable (empirical "
                      "Bayes: the marginal likelihood, MacKay's fixed point)",
            "scale": {f"{g}_{_unit(g)}": s for g, s in zip(groups.names, scales)},
            "start": {f"{g}_{_unit(g)}": s for g, s in zip(groups.names, groups.start)},
            "determined": {g: float(v) for g, v in zip(groups.names, gamma)} if gamma else {},
            "n_parameters": {g: int(len(i)) for g, i in zip(groups.names, groups.index)},
            "iterations": len(history), "converged": converged,
            "log_evidence": history[-1] if history else None,
            "sigma_contact_mm": sigma_c, "collapsed": collapsed, "floor_rule": FLOOR_RULE}


#: How a collapsed width is handled (reported in ``solver.prior.floor_rule``).
FLOOR_RULE = ("a length or angle width the evidence drives to its floor, or whose group the "
              "data determine less than one parameter of, is held at the model's own sd "
              "(manufacturing tolerances) and the fit solved once more; a joint-error kind "
              "so collapsed is switched off, as the evidence says")

#: The groups the floor rule holds at the model's own sd: the manufacturing tolerances.
HELD_GROUPS = ("length", "angle")


def _collapsed(groups, scales, gamma) -> dict:
    """``{group: {scale, determined, start, held}}`` of the groups whose width the
    evidence drove to its floor or that the data determine less than one parameter of."""
    out = {}
    for g, s, s0, gm in zip(groups.names, scales, groups.start, gamma):
        floor = s <= evidence.MIN_FRACTION * s0 * (1 + 1e-6)
        if floor or gm < 1.0:
            out[g] = {"scale": float(s), "determined": float(gm), "start": float(s0),
                      "at_floor": bool(floor), "held": g in HELD_GROUPS}
    return out


def _hold(problem, solver, pack, x, options, bounds, groups, scales, collapsed, contact):
    """One MAP solve with the collapsed manufacturing groups at the model's own sd:
    ``(x, scales, stats, iterations, [log_evidence])``, None if nothing is held or the
    solve fails (the evidence's widths then stand)."""
    held = [g for g, c in collapsed.items() if c["held"]]
    if not held:
        return None
    new = [s0 if g in held else s for g, s, s0 in zip(groups.names, scales, groups.start)]
    precision = groups.precision(new, problem.x_to_file, problem.nx)
    data = pack(options, precision)
    sol = solver(x0=x, p=data["P"], lbx=bounds[0], ubx=bounds[1])
    stats = solver.stats()
    if not stats["success"]:
        return None
    x = np.asarray(sol["x"]).ravel()
    res, J = problem.evaluate(x, data)
    rss = float(sum(np.sum(v ** 2) for v in res.values()))
    c = None
    if contact is not None:
        c = (contact[0], res["contact"].ravel()[contact[1]] * options.sigma_contact,
             options.sigma_contact)
    step = evidence.evidence_step(J, x, rss, precision, groups, problem.x_to_file, new, c)
    return x, new, stats, int(stats.get("iter_count", 0)), [step.log_evidence]
