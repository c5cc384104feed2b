"""Joint-error terms chosen by the data: ``--nongeometric none | h<k> | compliance | auto``.

A geometric model (fixed link transforms and joint-zero offsets) has a floor:
what the joints do between their zero and their angle is not in it. Two kinds
of joint-error terms (:mod:`symcal.kinematics.model`) add to each joint angle:

- **harmonics** ``a sin(k q_j) + b cos(k q_j)``: encoder and bearing
  eccentricity, transmission error;
- **compliance** ``c_j tau_j(q)``: the joint yields under the gravity torque
  of the links beyond it (:func:`symcal.kinematics.chain.gravity_torques_sx`,
  a documented proxy of 1 kg at the middle of every link: ``c_j`` scales its
  joint's torque, so only the torque's shape over the configurations counts).

How many? Not a constant chosen on the arms at hand. The terms of each kind
carry a Gaussian prior with one scale, chosen with the prior's other scales
by the evidence (:mod:`symcal.fit.evidence`): a kind the data do not support
has its scale driven towards zero. ``auto`` then compares candidate models by
that same marginal likelihood (the evidence of each model at its own best
scales: Occam's factor counts every added term): the harmonic orders
``0, 1, 2, ...`` without and with compliance, each order search stopping at the
first order that does not raise the evidence (or whose new terms the data
determine less than one parameter's worth of: MacKay's ``gamma`` below 1, a
kind the evidence has switched off), and keeps the largest.

The only numbers here are the starts of the evidence loop for the terms'
scales (:data:`HARMONIC_PRIOR_DEG`, :data:`COMPLIANCE_PRIOR_DEG_PER_NM`); the
loop moves them to what the data say.
"""

from __future__ import annotations

from dataclasses import replace

from ..errors import InputError
from ..fit.groups import without_groups
from ..kinematics.model import COMPLIANCE_PRIOR_DEG_PER_NM, HARMONIC_PRIOR_DEG, MAX_HARMONIC
from ..kinematics.terms import Terms, with_terms

__all__ = ["HARMONIC_PRIOR_DEG", "COMPLIANCE_PRIOR_DEG_PER_NM", "Terms", "parse_mode",
           "with_terms", "solve_nongeometric"]

def parse_mode(text: str):
    """``"none"``, ``"model"``, ``"auto"`` or a :class:`Terms` (``"compliance+h2"``).

    Raises
    ------
    InputError
        For anything else, or an order outside ``1..MAX_HARMONIC``.
    """
    t = str(text).strip().lower()
    if t in ("none", "model", "auto"):
        return t
    order, compliance = 0, False
    for part in t.split("+"):
        part = part.strip()
        if part in ("c", "compliance"):
            compliance = True
        elif part.startswith("h") and part[1:].isdigit():
            order = int(part[1:])
            if not 1 <= order <= MAX_HARMONIC:
                raise InputError(f"--nongeometric {text}: the harmonic order must be "
                                 f"1..{MAX_HARMONIC}")
        else:
            raise InputError(
                f"--nongeometric {text!r}: expected none, model, auto, h1..h{MAX_HARMONIC} "
                "(sin and cos of k q on every joint, k up to the order), compliance, or "
                "compliance+h<k>")
    return Terms(order, compliance)


def _default_solve(m, c, o, x0=None, compiled=True):
    from ..fit.identify import Identification

    return Identification(m, c, compiled=compiled).solve(o, x0=x0)


def _warm_start(m, prev_model, prev):
    """`m` with its prior scales starting where `prev`'s evidence ended, and the decision
    vector of `prev` mapped onto `m`'s (same names, same centres; new terms at 0).

    Only the starts change: the evidence's fixed point does not depend on them
    (tests/test_nongeometric.py), and fewer MAP solves reach it.
    """
    import numpy as np

    from ..fit.evidence import group_of

    scale = (prev.solver.get("prior") or {}).get("scale") or {}
    by_group = {k.rsplit("_", 1)[0]: v for k, v in scale.items()}
    prior = {n: by_group.get(group_of(m, n), sd) for n, sd in m.prior.items()}
    m = replace(m, prior=prior)
    old = list(prev_model.identified)
    xp = np.asarray(prev.x, float)
    x0 = np.zeros(len(m.identified) + len(xp) - len(old))
    for i, n in enumerate(m.identified):
        if n in old:
            x0[i] = xp[old.index(n)]
    x0[len(m.identified):] = xp[len(old):]
    return m, x0


def solve_nongeometric(model, campaign, options, mode, *, progress=None, solve=None):
    """Solve with the joint-error terms `mode` asks for.

    Parameters
    ----------
    mode : {"none", "model", "auto"} or Terms
        ``none``: the geometric part of `model`; ``model``: `model` as it is
        (with the terms its file declares); a :class:`Terms`: those terms on
        every joint; ``auto``: the terms of the largest evidence.
    progress : callable, optional
        ``progress(message)`` after each candidate of ``auto``.
    solve : callable, optional
        ``solve(model, campaign, options, x0=None) -> Result``. The default
        builds an :class:`~symcal.fit.identify.Identification`; ``auto`` runs
        its candidates on CasADi's virtual machine (no C compile for each),
        each warm-started from the one before it (:func:`_warm_start`).

    Returns
    -------
    (model, result) : the model that was solved and its :class:`Result`,
    whose ``solver["nongeometric"]`` says what was chosen and why.
    """
    if mode == "model":
        result = (solve or _default_solve)(model, campaign, options)
        info = {"mode": "model", "terms": list(model.terms),
                "reason": "the terms the model file declares"}
        return model, _with_info(result, info, model)
    if mode == "none":
        m = model.geometric()
        return m, _with_info((solve or _default_solve)(m, campaign, options),
                             {"mode": "none", "terms": [], "reason": "geometric model"})
    if mode != "auto":
        m, dropped = _separable(with_terms(model, mode), campaign)
        info = {"mode": mode.label, "terms": list(m.terms), "dropped": dropped,
                "reason": f"{mode.label} on every joint, as asked" + _dropped_text(dropped)}
        return m, _with_info((solve or _default_solve)(m, campaign, options), info, m)
    if options.prior != "evidence":
        raise InputError("--nongeometric auto compares models by the evidence: it needs "
                         "--prior evidence")
    if solve is None:
        def solve(m, c, o, x0=None):
            return _default_solve(m, c, o, x0, compiled=False)
    table, tried, geometric = _auto_candidates(model, campaign, options, solve, progress)
    if not tried:
        raise InputError("--nongeometric auto: the geometric solve did not converge; solve "
                         "with --nongeometric none to see why")
    ev, m, r, terms, dropped = max(tried, key=lambda t: t[0])
    r = _with_groups_left_out(r, geometric, m, campaign)
    ev0 = table[0]["log_evidence"]
    gain = [f"{t['terms']}: {t['log_evidence'] - ev0:+.1f}" for t in table[1:]
            if t["log_evidence"] is not None and ev0 is not None]
    excluded = [f"{t['terms']} ({t['excluded']})" for t in table if t.get("excluded")]
    info = {"mode": "auto", "chosen": terms.label, "order": terms.order,
            "compliance": terms.compliance, "terms": list(m.terms), "candidates": table,
            "dropped": dropped,
            "reason": (f"{terms.label}: the largest evidence of the identifiable candidates "
                       f"(log evidence against the geometric model: {', '.join(gain) or 'none'};"
                       " each search over the harmonic order stops at the first order that "
                       "does not raise it, whose new terms the data do not determine (less "
                       "than one parameter's worth), or that is no candidate: a fit not of "
                       "full rank or not calibrated, or a term whose std exceeds its prior's "
                       "size)" + (f"; no candidate: {'; '.join(excluded)}" if excluded else "")
                       + _dropped_text(dropped))}
    return m, _with_info(r, info, m)


#: The prior size of each kind of term (:func:`with_terms`' defaults): a kept term whose
#: std exceeds it is one the data do not determine.
_TERM_PRIOR = {"harmonic": HARMONIC_PRIOR_DEG, "compliance": COMPLIANCE_PRIOR_DEG_PER_NM}


def _undetermined(r) -> list:
    """The terms of the fit `r` the data do not determine: no std, or a std (the data's
    own) above the prior's size of its kind."""
    from ..kinematics.model import parse_term

    out = []
    for name, p in r.parameters.items():
        t = parse_term(name)
        if t is not None:
            size = _TERM_PRIOR["compliance" if t[1] == "g" else "harmonic"]
            if p.get("std") is None or p["std"] > size:
                out.append(name)
    return out


def _without(m, names):
    """`m` without the joint-error terms `names`."""
    from .selection import _keep

    names = set(names)
    kept = _keep(m, [n for n in m.identified if n not in names])
    return replace(kept, terms={k: v for k, v in m.terms.items() if k not in names})


def _not_a_candidate(r, geometric_verdict) -> str:
    """Why the fit `r` of a candidate is no candidate ('' if it is one): rank deficient,
    not calibrated where the geometric fit is, or a term the data do not determine."""
    ana = r.analysis or {}
    rank = ana.get("rank_all_parameters", ana.get("rank"))
    n = ana.get("n_parameters")
    if rank is not None and n is not None and rank < n:
        return f"rank {rank} of {n}"
    if geometric_verdict == "calibrated" and r.verdict != "calibrated":
        return f"verdict {r.verdict}"
    bad = _undetermined(r)
    if bad:
        return f"{len(bad)} term(s) the data do not determine ({', '.join(bad[:3])}...)"
    return ""


def _solve_candidate(model, terms, campaign, options, solve, prev):
    """Solve one candidate: its separable terms, and once more without the terms the data
    do not determine (std above the prior's size), if any. ``(model, result, dropped)``,
    `dropped` ``{term: [what it is confused with]}`` (``["undetermined"]`` for those)."""
    m, dropped = _separable(with_terms(model, terms), campaign)
    x0 = None
    if prev is not None and prev[1].success and not prev[1].residuals.get("rejected_groups"):
        m, x0 = _warm_start(m, *prev)  # (a fit without some groups has other centres)
    r = solve(m, campaign, options, x0)
    bad = _undetermined(r) if r.success else []
    if bad and len(bad) < len(m.terms):
        m2, x2 = _warm_start(_without(m, bad), m, r)
        r = solve(m2, campaign, options, x2)
        m, dropped = m2, {**dropped, **{k: ["undetermined"] for k in bad}}
    return m, r, dropped


def _auto_candidates(model, campaign, options, solve, progress):
    """Solve the candidates of ``auto`` in order; ``(table, tried, geometric)``, `tried` the
    identifiable candidates as ``(log evidence, model, result, terms, dropped)``,
    `geometric` the geometric fit's result (None if there was none). The candidates after
    it are solved without the groups it left out as wrong as a whole."""
    table, tried, prev, geometric = [], [], None, None
    for compliance in (False, True):
        # each chain starts from the geometric fit, and must beat it
        best_here, prev = (None, None) if geometric is None else (table[0]["log_evidence"],
                                                                  geometric)
        for order in range(0, MAX_HARMONIC + 1):
            terms = Terms(order, compliance)
            m, r, dropped = _solve_candidate(model, terms, campaign, options, solve, prev)
            prev = (m, r)
            if geometric is None:
                geometric = prev
                # every candidate is judged on the rows the geometric fit kept: without the
                # groups it left out as wrong as a whole (their evidences compare)
                gone = [g for e in r.residuals.get("rejected_groups") or [] for g in e["groups"]]
                campaign = without_groups(campaign, gone) if gone else campaign
            prior = r.solver.get("prior") or {}
            ev = prior.get("log_evidence") if r.success else None
            row = {"terms": terms.label, "n_terms": len(m.terms), "success": bool(r.success),
                   "log_evidence": ev, "scale": prior.get("scale"), "verdict": r.verdict}
            new = "compliance" if (compliance and order == 0) else "harmonic"
            if order == 0 and not compliance:
                new = None  # the geometric fit
            else:
                row["excluded"] = _not_a_candidate(r, geometric[1].verdict) if r.success else ""
            table.append(row)
            if progress:
                progress(f"{terms.label}: log evidence "
                         f"{'-' if ev is None else format(ev, '.1f')}"
                         + (f" (no candidate: {row['excluded']})" if row.get("excluded") else ""))
            used = new is None or (prior.get("determined") or {}).get(new, 0.0) >= 1.0
            if (ev is None or not used or row.get("excluded")
                    or (best_here is not None and ev <= best_here)):
                break
            best_here = ev
            tried.append((ev, m, r, terms, dropped))
    return table, tried, None if geometric is None else geometric[1]


def _with_groups_left_out(r, geometric, m, campaign):
    """`r`, a candidate solved without the groups the geometric fit left out as wrong as a
    whole, saying so as that fit does (``rejected_groups``, their lines) and recording the
    campaign it was given (``solved_on``)."""
    import numpy as np

    from ..fit.belongs import solved_on

    bad = (geometric.residuals.get("rejected_groups") or []) if geometric is not None else []
    if r is geometric or not bad:
        return r
    groups = [g for e in bad for g in e["groups"]]
    gone = sorted(int(v) for v in campaign.line[np.isin(campaign.group, groups)])
    res = {**r.residuals, "rejected_groups": bad + list(r.residuals.get("rejected_groups") or []),
           "rows_rejected": r.residuals["rows_rejected"] + len(gone),
           "rejected_lines": sorted(list(r.residuals["rejected_lines"]) + gone)}
    said = [w for w in geometric.warnings if w.startswith("left out as wrong as a whole")]
    return replace(r, residuals=res, warnings=said + list(r.warnings),
                   solver={**r.solver, "solved_on": solved_on(m, campaign)})


def _separable(model, campaign):
    """`model` without the terms `campaign` cannot tell from the others (and which)."""
    from .selection import select_terms

    m, dropped = select_terms(model, campaign)
    return m, {k: sorted(v) for k, v in dropped.items()}


def _dropped_text(dropped) -> str:
    """One readable clause: how many terms were left out, on which joints, and why
    (``solver.nongeometric.dropped`` keeps what each is confused with)."""
    from ..kinematics.model import parse_term

    if not dropped:
        return ""
    joints = {}
    for k in dropped:
        j, kind, order = parse_term(k)
        joints.setdefault("compliance" if kind == "g" else f"h{order}", set()).add(j)
    where = "; ".join(f"{kind} of joint{'s' if len(js) > 1 else ''} "
                      f"{', '.join(map(str, sorted(js)))}" for kind, js in joints.items())
    silent = sum(1 for v in dropped.values() if not v)
    loose = sum(1 for v in dropped.values() if list(v) == ["undetermined"])
    return (f"; left out: {len(dropped)} term(s) ({where}): "
            f"{len(dropped) - silent - loose} not separable from other parameters, {silent} "
            f"with no effect, {loose} not determined by the data (std above the prior's size)"
            " (solver.nongeometric.dropped names what each is confused with)")


def _with_info(result, info, model=None):
    if model is not None and model.has_compliance:
        info = {**info, "masses": "model" if model.masses else "proxy",
                "reason": info["reason"] + ("; gravity torques from the model's masses"
                                            if model.masses else
                                            "; gravity torques from the proxy (1 kg at the "
                                            "middle of every link: the model has no masses, "
                                            "from a URDF's <inertial> or [[mass]] tables)")}
    return replace(result, solver={**result.solver, "nongeometric": info})
