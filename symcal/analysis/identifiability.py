"""Identifiability of the robot parameters from a campaign's Jacobian.

All figures refer to the robot parameters only: the sphere centres (nuisance
parameters) are eliminated by projecting the robot columns onto the orthogonal
complement of the sphere columns, ``J_r = (I - Q Q^T) J_robot`` with ``Q`` an
orthonormal basis of the sphere columns. ``J_r^T J_r`` is the Schur complement
of the sphere block in ``J^T J``: the information left on the robot
parameters once the spheres are estimated too.

Column scaling
--------------
``"norm"`` (default) divides every column by its Euclidean norm, so that the
singular values do not depend on the units. ``"range"`` multiplies every
column by the expected deviation range of its parameter (e.g. 1 mm and
0.1 deg), so that a singular value is the residual change, in sigmas, caused by
a typical error along that direction.

Numerical rank
--------------
A scaled singular value ``s_i`` counts towards the rank when
``s_i > RANK_RTOL * s_max``. :data:`RANK_RTOL` is 1e-4: a direction along
which a unit change moves the residuals 10,000 times less than along the best
one is, for 0.02 mm centring noise, below what any realistic campaign can
resolve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RANK_RTOL", "WEAK_RTOL", "eliminate_nuisance", "scale_columns", "spectrum",
           "decompose", "solve_figures", "covariance", "null_directions", "observability_indices",
           "describe_direction", "AnalysisSettings", "analyze_campaign",
           "format_analysis"]

from .base import base_parameters
from ..fit.information import (NULL_PARTICIPATION, RANK_RTOL, WEAK_RTOL, ZERO_COLUMN_RTOL,  # noqa: F401
                          covariance, decompose, describe_null, eliminate_nuisance,
                          observability_indices,
                          null_directions, scale_columns, solve_figures, spectrum,
                          tool_position_std, weak_directions)


#: |rho| above which two parameters are named a strongly correlated pair.
CORRELATED = 0.9


def describe_direction(direction: dict, model, not_seen: bool = False) -> str:
    """Words for an unidentifiable direction ``{name: weight}`` (weights of a unit vector)."""
    names = list(direction)
    if not_seen or len(names) == 1:
        return (f"{names[0]}: not seen by this campaign (its Jacobian column is zero once the "
                "free sphere or socket centres are estimated)")
    w = np.array([direction[n] for n in names])
    lengths = np.array([0.0 if model.is_angle(n) else model.value(n) for n in names])
    if np.linalg.norm(lengths) > 0:
        cos = abs(w @ lengths) / (np.linalg.norm(w) * np.linalg.norm(lengths))
        if cos > 0.9:
            return ("a global length scale: all lengths (and the sphere positions) growing in "
                    "proportion; only a known distance fixes it")
    top = np.argsort(-np.abs(w))
    if abs(w[top[0]]) > 0.95:
        return f"{names[top[0]]} alone: it has (almost) no effect on the measurements"
    parts = [names[i] for i in top[:3] if abs(w[i]) > 0.2] or [names[i] for i in top[:2]]
    return f"a trade-off between {' and '.join(parts)}: the data cannot tell them apart"


# -- the whole analysis ------------------------------------------------------------------
@dataclass(frozen=True)
class AnalysisSettings:
    """Settings of :func:`analyze_campaign`.

    Attributes
    ----------
    sigma : float or None, [mm]
        Point-row sigma (distance rows use ``sqrt(2) sigma``). None: 0.02 mm at
        the nominal parameters, or the sigma the solve used when a result is
        given.
    sigma_contact, sigma_spacing : float or None, [mm]
        Contact-row and spacing sigmas. None: 0.2 and 0.01 mm at the nominal
        parameters, or the sigmas the solve used (the contact sigma perhaps
        estimated) when a result is given.
    sigma_tracker, tracker_ppm, sigma_tracker_angle : float or None, [mm], [um/m], [deg]
        The instrument of tracker rows (:class:`symcal.fit.options.SolveOptions`'). None:
        the solve's, when a result is given, else SolveOptions' defaults.

    With a result, the rows it rejected are left out and the covariance is
    scaled by the solve's ``max(1, sigma_0)``, so that the standard deviations
    are the solve's own.
    scaling : {"norm", "range"}
        Column scaling of the singular values, rank and observability indices.
    length_range, angle_range : float, [mm], [deg]
        Expected deviation ranges used by ``scaling="range"``.
    n_poses : int
        Random poses (inside the joint limits) for the predicted tool-position
        uncertainty.
    seed : int
    """

    sigma: float | None = None
    sigma_contact: float | None = None
    sigma_spacing: float | None = None
    sigma_tracker: float | None = None
    tracker_ppm: float | None = None
    sigma_tracker_angle: float | None = None
    scaling: str = "norm"
    length_range: float = 1.0
    angle_range: float = 0.1
    n_poses: int = 500
    seed: int = 0


def analyze_campaign(model, campaign, result=None, settings: AnalysisSettings | None = None):
    """Identifiability of `model`'s parameters from `campaign`.

    Parameters
    ----------
    model : RobotModel
    campaign : Campaign
    result : Result, optional
        Evaluate at its identified parameters and spheres (otherwise at the
        nominal parameters and the initial sphere centres); parameters it
        holds at a bound are left out of the covariance.
    settings : AnalysisSettings, optional

    Returns
    -------
    dict
        ``n_parameters, rank, condition_number, singular_values,
        unidentifiable, weak, base_parameters, observability, std,
        correlation, correlated_pairs, tool_position_std``, and the settings
        used. Directions are ``{name: weight}`` in parameter units, sorted by
        ``|weight|``, each with a sentence in ``meaning``.
    """
    from ..errors import InputError
    from ..fit.identify import Identification

    st = settings or AnalysisSettings()
    if st.scaling not in ("norm", "range"):
        raise InputError(f"scaling must be 'norm' or 'range', got {st.scaling!r}")
    if len(campaign.tracker_rows):
        from .tracker import analyze_tracker
        return analyze_tracker(model, campaign, result, st)
    ident = Identification(model, campaign)
    names, nid = list(ident.names), ident.nid
    at = _evaluation_point(ident, campaign, result, st)
    data = ident._data(campaign.xyz, at["keep"], at["options"], at["C0"])
    _, _, J = ident.residuals_and_jacobian(at["x"], data)
    J_file = J.copy()
    J_file[:, :nid] /= ident.x_to_file
    m = J.shape[0]
    Jr = eliminate_nuisance(J_file, nid)
    if np.abs(Jr).max() <= ZERO_COLUMN_RTOL * max(np.abs(J_file).max(), 1e-300):
        raise InputError("rank 0: the campaign does not see any identified parameter "
                         "(every Jacobian column is zero)")
    ranges = np.array([st.angle_range if model.is_angle(n) else st.length_range for n in names])
    dec = decompose(Jr, mode=st.scaling, ranges=ranges)
    s, rank, cond = dec.s, dec.rank, dec.cond
    unident = null_directions(dec, names)
    weak = weak_directions(dec, names)
    for d in unident + weak:
        d["meaning"] = describe_direction(d["direction"], model, d["not_seen"])
    base = base_parameters(Jr, names)
    obs = observability_indices(s, m)
    free = ~at["at_bound"]
    held, Jc = _held_by_prior(model, unident, names, Jr)
    std, corr, fnames, pairs, cov, fdec = _covariance_figures(Jc, names, free, at["std_scale"])
    tool = _tool_uncertainty(model, ident.chain, names, at["dev"], free, cov, fdec, st)
    opts, keep = at["options"], at["keep"]
    return {
        "n_parameters": nid, "rank": rank, "condition_number": cond,
        "singular_values": [float(v) for v in s],
        "unidentifiable": unident, "weak": weak, "held_by_prior": held,
        "base_parameters": base,
        "observability": obs,
        "std": std,
        "correlation": {"names": fnames, "matrix": np.where(np.isfinite(corr), corr, None).tolist()},
        "correlated_pairs": pairs,
        "tool_position_std": tool,
        "at_bound_excluded": [n for n, a in zip(names, at["at_bound"]) if a],
        "tool_note": _tool_note(model, campaign),
        "settings": {"sigma_mm": opts.sigma_point, "sigma_contact_mm": opts.sigma_contact,
                     "std_scale": at["std_scale"], "rows_left_out": int((~keep).sum()),
                     "has_contact": bool(np.any(campaign.kind == "contact")),
                     "sigma_spacing_mm": opts.sigma_spacing, "scaling": st.scaling, "rank_rtol": RANK_RTOL,
                     "weak_rtol": WEAK_RTOL, "evaluated_at": "result" if result else "nominal",
                     "rows": int(campaign.n_rows), "residuals": int(m)},
    }


def _evaluation_point(ident, campaign, result, st) -> dict:
    """Where the analysis is evaluated: the nominal model, or a result with its sigmas,
    its rejected rows left out and its ``max(1, sigma_0)`` scale."""
    from ..errors import InputError
    from ..fit.identify import SolveOptions, initial_sphere_centres

    names, nid = list(ident.names), ident.nid
    sigma = st.sigma
    at_bound = np.zeros(nid, bool)
    if result is not None:
        missing = [n for n in names if n not in result.parameters]
        if missing:
            raise InputError(f"the result has no value for {', '.join(missing)}: it was not "
                             "solved with this model")
        unknown = [g for g in ident.groups if g not in result.spheres]
        if unknown:
            raise InputError(f"the result has no sphere {', '.join(unknown)}: it was not solved "
                             "on this campaign")
        dev = np.array([result.parameters[n]["deviation"] for n in names])
        at_bound = np.array([bool(result.parameters[n].get("at_bound")) for n in names])
        C0 = np.array([result.spheres[g] for g in ident.groups], dtype=float).reshape(-1, 3)
        x = np.concatenate([dev / ident.x_to_file, np.zeros(3 * len(ident.groups))])
        used = result.solver
        sigma = used.get("sigma_point_mm", 0.02) if sigma is None else sigma
        sigma_distance = used.get("sigma_distance_mm") if st.sigma is None else None
        sigma_contact = (used.get("sigma_contact_mm", 0.2) if st.sigma_contact is None
                         else st.sigma_contact)
        sigma_spacing = (used.get("sigma_spacing_mm", SolveOptions.sigma_spacing)
                         if st.sigma_spacing is None else st.sigma_spacing)
        std_scale = result.analysis.get("std_scale")
        if std_scale is None:  # a result written before the max(1, sigma_0) rule
            std_scale = max(1.0, result.analysis.get("sigma_posterior") or 1.0)
        rejected = set(result.residuals.get("rejected_lines", []))
        keep = ~np.isin(campaign.line, sorted(rejected)) if rejected else np.ones(campaign.n_rows,
                                                                                  bool)
    else:
        C0 = initial_sphere_centres(ident.chain, campaign)
        x = np.zeros(ident.nx)
        dev = np.zeros(nid)
        sigma_distance, std_scale = None, 1.0
        sigma_contact = SolveOptions.sigma_contact if st.sigma_contact is None else st.sigma_contact
        sigma_spacing = SolveOptions.sigma_spacing if st.sigma_spacing is None else st.sigma_spacing
        keep = np.ones(campaign.n_rows, bool)
    sigma = 0.02 if sigma is None else float(sigma)
    for flag, v in (("--sigma", sigma), ("--sigma-contact", sigma_contact),
                    ("--sigma-spacing", sigma_spacing)):
        if not (v is not None and float(v) > 0):
            raise InputError(f"{flag} must be positive, got {v}")
    opts = SolveOptions(sigma_point=sigma, sigma_distance=sigma_distance,
                        sigma_contact=float(sigma_contact), sigma_spacing=float(sigma_spacing))
    return {"x": x, "dev": dev, "C0": C0, "at_bound": at_bound, "keep": keep, "options": opts,
            "std_scale": std_scale}


def _held_by_prior(model, unident, names, Jr):
    """``(held, J)``: the parameters of the data's null directions that the model's prior holds
    (a *weak* parameter kept by ``urdf import`` is unseen at the nominal's exact geometry; the
    solve's prior holds it, as the contact planner's criterion does), and `Jr` with the prior's
    rows on those parameters appended, so their std is the prior's, not unbounded."""
    free = {k for d in unident if not d.get("not_seen")
            for k, w in d["direction"].items() if abs(w) > 0.05}
    held = [n for n in names if n in free and np.isfinite(float(model.prior.get(n, np.inf)))]
    if not held:
        return [], Jr
    rows = np.zeros((len(held), len(names)))
    for i, n in enumerate(held):
        rows[i, names.index(n)] = 1.0 / float(model.prior[n])
    return held, np.vstack([Jr, rows])


def _covariance_figures(Jr, names, free, std_scale):
    """Covariance on the identifiable subspace of the free parameters: std, correlation and
    the pairs correlated above 0.9."""
    fnames = [n for n, f in zip(names, free) if f]
    cov, fdec = covariance(Jr[:, free])
    cov = cov * std_scale ** 2
    in_null = fdec.in_null
    std_f = np.sqrt(np.clip(np.diag(cov), 0, None))
    std = {n: None for n in names}
    for k, n in enumerate(fnames):
        std[n] = None if in_null[k] else float(std_f[k])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std_f, std_f)
    corr[in_null] = np.nan
    corr[:, in_null] = np.nan
    pairs = []
    for i in range(len(fnames)):
        for j in range(i + 1, len(fnames)):
            if np.isfinite(corr[i, j]) and abs(corr[i, j]) > CORRELATED:
                pairs.append({"a": fnames[i], "b": fnames[j], "rho": float(corr[i, j])})
    pairs.sort(key=lambda p: -abs(p["rho"]))
    return std, corr, fnames, pairs, cov, fdec


def _tool_uncertainty(model, chain, names, dev, free, cov, fdec, st) -> dict:
    """Predicted tool-position uncertainty over random poses inside the joint limits:
    unbounded (None) where an unidentifiable direction moves the tool."""
    rng = np.random.default_rng(st.seed)
    lim = model.limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (st.n_poses, model.n_joints))
    p_file = model.with_deviations(dict(zip(names, dev))).nominal_vector()
    unit = np.where([model.is_angle(n) for n in names], np.pi / 180.0, 1.0)
    Jp = chain.tool_position_jacobian(q, p_file)[:, :, model.identified_index] * unit
    pos_std = tool_position_std(Jp[:, :, free], cov, fdec)
    bounded = np.isfinite(pos_std)
    return {"rms_mm": float(np.sqrt(np.mean(pos_std ** 2))) if bounded.all() else None,
            "max_mm": float(np.max(pos_std)) if bounded.all() else None,
            "n_poses": st.n_poses, "n_unbounded": int((~bounded).sum()),
            "note": (f"unbounded at {int((~bounded).sum())} of {st.n_poses} poses: an "
                     "unidentifiable direction moves the tool" if not bounded.all() else "")}


def _tool_note(model, campaign) -> str:
    """Words on what the tool and the measurement kinds can see."""
    n = model.n_joints
    parts = []
    if model.tool_kind == "point":
        parts.append(f"the tool is a point (a ball or probe tip) with 3 offsets "
                     f"(a{n}, a{n + 1}, d{n + 1} from the last joint frame) and no orientation: "
                     f"joint {n}'s zero offset and the tool angles are not modelled")
    if np.any(campaign.kind == "contact") or np.any(campaign.kind == "point"):
        parts.append("the free sphere or socket centres absorb the base frame: theta1 and d1 "
                     "(the base rotation and height) are never seen")
    if not campaign.has_length_reference:
        parts.append("no distance or spacing fixes the length scale")
    return ("note: " + "; ".join(parts) + ".") if parts else ""


def format_analysis(a: dict, units: dict | None = None) -> str:
    """A readable terminal report of :func:`analyze_campaign`'s output."""
    s = a["settings"]
    sig = (f"sigma point {s['sigma_mm']:.4g} mm, contact {s['sigma_contact_mm']:.4g} mm, spacing "
           f"{s['sigma_spacing_mm']:.4g} mm" if s.get("has_contact") else f"sigma {s['sigma_mm']:.4g} mm")
    out = [f"identifiability of {a['n_parameters']} parameters from {a['settings']['rows']} rows "
           f"({a['settings']['residuals']} residuals), {sig}, "
           f"scaling '{a['settings']['scaling']}', at {a['settings']['evaluated_at']} parameters",
           f"rank {a['rank']} of {a['n_parameters']} (tolerance {a['settings']['rank_rtol']:g} "
           f"x s_max), condition number {a['condition_number']:.4g}",
           "observability: " + ", ".join(f"{k} {v:.4g}" for k, v in a["observability"].items())]
    for title, dirs in (("unidentifiable", a["unidentifiable"]), ("weak", a["weak"])):
        for d in dirs:
            if d.get("not_seen"):
                out.append(f"{title}: {d['meaning']}")
                continue
            w = ", ".join(f"{k} {v:+.2f}" for k, v in list(d["direction"].items())[:6])
            out.append(f"{title} direction (s = {d['singular_value']:.3g}): {w}")
            out.append(f"    {d['meaning']}")
    if a.get("held_by_prior"):
        out.append(f"held by the model's prior, as the solve holds them: "
                   f"{', '.join(a['held_by_prior'])} (their std is the prior's: at the nominal's "
                   "exact geometry no row sees them; a real arm's deviations may; analyze "
                   "--result evaluates at the solve's parameters)")
    if a.get("tool_note"):
        out.append(a["tool_note"])
    b = a["base_parameters"]
    out.append(f"base parameters ({len(b['base'])}): {' '.join(b['base'])}")
    for name, combo in b["redundant"].items():
        expr = " ".join(f"{c:+.4g}*{k}" for k, c in combo.items()) if combo else "no effect"
        out.append(f"    {name} = {expr}")
    out.append(f"{'parameter':<10}{'std':>12}")
    for name, sd in a["std"].items():
        u = (units or {}).get(name, "")
        out.append(f"{name:<10}{(f'{sd:.5f}' if sd is not None else 'n/a'):>12} {u}")
    if a["correlated_pairs"]:
        out.append(f"correlated pairs (|rho| > {CORRELATED}): " + ", ".join(
            f"{p['a']}/{p['b']} {p['rho']:+.3f}" for p in a["correlated_pairs"]))
    else:
        out.append(f"correlated pairs (|rho| > {CORRELATED}): none")
    t = a["tool_position_std"]
    if t["rms_mm"] is None:
        out.append(f"predicted tool-position std over {t['n_poses']} random poses: unbounded "
                   f"({t['note']})")
    else:
        out.append(f"predicted tool-position std over {t['n_poses']} random poses: rms "
                   f"{t['rms_mm']:.4f} mm, max {t['max_mm']:.4f} mm")
    return "\n".join(out)
