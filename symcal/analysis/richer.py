"""A model too poor for its data is never ``calibrated`` silently.

An imported arm identifies the parameters :func:`symcal.analysis.selection.select_identified`
chose on a synthetic campaign. If the real rows ask for more (a parameter the
selection judged redundant, a set narrowed by hand), the fit does not fail: the
contact sigma estimated from the data grows until it covers the model error,
and the verdict reads ``calibrated``. So the identified set is tested against
the richest one: **every candidate parameter** of the tool kind
(:func:`symcal.robots.urdf.candidate_parameters`) that some geometry near the
nominal can identify, each extra one under the model's prior of its kind, fitted on the same rows with the same rule for the
prior's widths and the contact sigma. The two are compared by their evidence
(the marginal likelihood, which charges the extra parameters Occam's factor,
so an estimated sigma cannot hide a missing parameter: the richer fit explains
the same rows with a smaller sigma, and its evidence says by how much):

- the richer set wins decisively (log evidence above :data:`DECISIVE`, odds of
  100 to 1, "decisive" on Jeffreys' scale) and its own verdict is
  ``calibrated``: the richer set is the result;
- it wins decisively but is no calibration itself: the verdict is ``poor fit``,
  naming the parameters the model misses;
- otherwise the identified set stands.

Only for a model with a prior, solved with ``--prior evidence`` on contact rows
(an imported arm): the evidence is what makes the two comparable.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

__all__ = ["DECISIVE", "richer_candidates", "check_richer"]

#: Log evidence by which the richer set must beat the identified one: odds of 100 to 1.
DECISIVE = float(np.log(100.0))


def richer_candidates(model) -> list:
    """The candidate parameters of `model`'s tool kind that it does not identify."""
    from ..robots.urdf import candidate_parameters

    return [n for n in candidate_parameters(model, model.tool_kind) if n not in model.identified]


def _richer_model(model, extra):
    """`model` identifying every candidate it can on a real arm (the generic selection of
    :func:`~symcal.analysis.selection.select_identified`), each extra one under the mean
    prior sd of its kind."""
    from .selection import select_identified

    sds = {}
    for want in (True, False):
        v = [s for k, s in model.prior.items() if model.is_angle(k) == want]
        sds[want] = float(np.mean(v)) if v else None
    prior = dict(model.prior)
    for n in extra:
        if sds[model.is_angle(n)] is not None:
            prior[n] = sds[model.is_angle(n)]
    full = replace(model.with_identified(list(model.identified) + list(extra)), prior=prior)
    return select_identified(full)[0]


def check_richer(model, campaign, options, result, solve=None):
    """`result` (the fit of `model`), or the richer set's fit when the rows ask for it.

    Parameters
    ----------
    solve : callable, optional
        ``solve(model, campaign, options) -> Result`` (an
        :class:`~symcal.fit.identify.Identification` by default).

    Returns
    -------
    (model, result)
        The model and result that stand; ``result.solver["selection"]`` says
        what was compared and why (absent when no comparison applies).
    """
    ev0 = ((result.solver.get("prior") or {}).get("log_evidence"))
    if (options.prior != "evidence" or not model.prior or model.terms or ev0 is None
            or not (campaign.kind == "contact").any() or not result.success):
        return model, result
    extra = richer_candidates(model)
    if not extra:
        return model, result
    rich = _richer_model(model, extra)
    extra = [n for n in rich.identified if n not in model.identified]
    if not extra:
        return model, result
    if solve is None:
        from ..fit.identify import Identification

        def solve(m, c, o):
            return Identification(m, c).solve(o)
    r = solve(rich, campaign, options)
    ev1 = (r.solver.get("prior") or {}).get("log_evidence") if r.success else None
    gain = None if ev1 is None else float(ev1 - ev0)
    missing = _missing(r, extra)
    info = {"candidates": extra, "log_evidence_gain": gain, "decisive": DECISIVE,
            "missing": missing}
    if gain is None or gain <= DECISIVE:
        info["reason"] = ("the identified set stands: every candidate parameter does not "
                          "explain the rows decisively better (log evidence "
                          + ("-" if gain is None else f"{gain:+.1f}") + f", decisive above "
                          f"{DECISIVE:.1f})")
        return model, _with(result, info)
    what = ", ".join(missing[:6]) + (" ..." if len(missing) > 6 else "")
    if r.verdict == "calibrated":
        info["reason"] = (f"the richer set: every candidate parameter explains the rows "
                          f"decisively better than the identified set (log evidence "
                          f"{gain:+.1f}); the identified set missed {what}")
        return rich, _with(r, info)
    info["reason"] = (f"the identified set misses what the rows show (log evidence {gain:+.1f} "
                      f"for every candidate parameter), but the richer fit is '{r.verdict}'")
    return model, replace(_with(result, info), verdict="poor fit", verdict_reason=(
        f"the model misses {what}: every candidate parameter explains the rows decisively "
        f"better (log evidence {gain:+.1f}, odds above 100 to 1), so the estimated contact "
        f"sigma covers model error, not only seating noise; the richer fit is "
        f"'{r.verdict}' ({r.verdict_reason})"))


def _missing(r, extra) -> list:
    """The extra parameters of the richer fit, the most significant first, with the
    deviation in units of its std."""
    out = []
    for n in extra:
        p = r.parameters.get(n) or {}
        z = abs(p["deviation"]) / p["std"] if p.get("std") else 0.0
        out.append((z, f"{n} ({p.get('deviation', 0.0):+.3g} {p.get('unit', '')}, "
                       f"{z:.1f} std)"))
    return [t for _, t in sorted(out, key=lambda t: -t[0])]


def _with(result, info):
    return replace(result, solver={**result.solver, "selection": info})
