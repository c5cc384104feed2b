"""The :class:`Result` of a tracker identification: parameters, stations, targets, verdict.

The standard deviations come from the Jacobian with the stations and targets
eliminated (their Schur complement). Beyond the verdict's rank test, every
station must be fixed by its own rows (its 6 columns of full rank) and every
target by its rows: otherwise the verdict is ``not identifiable`` and names
the station's frame or the target, not a wrong transform.
"""

from __future__ import annotations

import numpy as np

from . import information
from .options import AT_BOUND_RTOL
from .result import Result
from .tracker_rows import RESIDUAL_DIM, STATION_DIM, TARGET_DIM
from .verdict import verdict_of

__all__ = ["tracker_result", "instruments_of", "frames_not_fixed", "FRAME_RTOL"]

#: A station's or target's columns are of full rank when their smallest singular value
#: exceeds this fraction of the largest (their units are mm and mrad, of one order).
FRAME_RTOL = 1e-6


def _rotvec_deg(R) -> list:
    """The rotation vector of `R` [deg]."""
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    ang = np.arccos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if ang < 1e-9:
        return (np.degrees(v / 2)).tolist()
    return (np.degrees(ang * v / (2 * np.sin(ang)))).tolist() if ang < np.pi - 1e-6 else \
        (np.degrees(ang) * np.sqrt(np.clip((np.diag(R) + 1) / 2, 0, None))).tolist()


def _rxyz(w) -> np.ndarray:
    c, s = np.cos(w), np.sin(w)
    Rx = np.array([[1, 0, 0], [0, c[0], -s[0]], [0, s[0], c[0]]])
    Ry = np.array([[c[1], 0, s[1]], [0, 1, 0], [-s[1], 0, c[1]]])
    Rz = np.array([[c[2], -s[2], 0], [s[2], c[2], 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def instruments_of(ident, x, start) -> dict:
    """Stations (instrument <- base) and targets (offset in the flange frame) at `x`."""
    from ..measurements.tracker import quaternion_from_rotation

    stations = {}
    for s in ident.stations:
        j = ident.station_cols[s]
        R0, t0 = start["stations"][s]
        R = R0 @ _rxyz(1e-3 * x[j:j + 3])
        stations[s] = {"rotation": R.tolist(), "rotation_vector_deg": _rotvec_deg(R),
                       "translation_mm": (t0 + x[j + 3:j + 6]).tolist()}
    targets = {}
    for t in ident.targets:
        j = ident.target_cols[t]
        entry = {"kind": ident.target_kind[t], "offset_mm": x[j:j + 3].tolist()}
        if ident.target_kind[t] == "tracker_pose":
            O = start["targets"][t][1] @ _rxyz(1e-3 * x[j + 3:j + 6])
            entry["rotation"] = O.tolist()
            entry["quaternion"] = quaternion_from_rotation(O).tolist()
        targets[t] = entry
    return {"frame": "each station: instrument <- base (p_instrument = R p_base + t)",
            "stations": stations, "targets": targets}


def frames_not_fixed(ident, J) -> list:
    """Sentences naming every station or target that its own rows do not fix."""
    out = []
    blocks = [(f"station {s!r}: its frame (the instrument <- base transform, 6 unknowns)",
               ident.station_cols[s], STATION_DIM, [g for g in ident.groups if g[2] == s])
              for s in ident.stations]
    blocks += [(f"target {t!r}: its offset on the flange ({TARGET_DIM[ident.target_kind[t]]} "
                "unknowns)", ident.target_cols[t], TARGET_DIM[ident.target_kind[t]],
                [g for g in ident.groups if g[3] == t]) for t in ident.targets]
    for what, j, dim, groups in blocks:
        rows = np.concatenate([np.arange(g[4], g[4] + RESIDUAL_DIM[g[0]] * len(g[1]))
                               for g in groups])
        s = np.linalg.svd(J[rows, j:j + dim], compute_uv=False)
        rank = int(np.sum(s > FRAME_RTOL * max(s.max(initial=0.0), 1e-300)))
        n_poses = sum(len(g[1]) for g in groups)
        if rank < dim:
            out.append(f"{what} is fixed in only {rank} of {dim} directions by its {n_poses} "
                       "row(s): give it at least 3 poses whose targets are not on one line")
    return out


def _residual_stats(ident, r, options, keep) -> dict:
    from .tracker import row_sigmas

    pos, ang = [], []
    for kind, rows, *_ , r0 in ident.groups:
        k = RESIDUAL_DIM[kind]
        block = r[r0:r0 + k * len(rows)].reshape(len(rows), k)[keep[rows]]
        sig = row_sigmas(ident.campaign.xyz[rows][keep[rows]], options)
        pos.append(np.linalg.norm(block[:, :3], axis=1) * sig)
        if k == 6:
            ang.append(np.degrees(np.linalg.norm(block[:, 3:], axis=1)
                                  * np.radians(options.sigma_tracker_angle)))
    pos = np.concatenate(pos)
    c = ident.campaign
    return {"tracker_rms_mm": float(np.sqrt(np.mean(pos ** 2))),
            "tracker_angle_rms_deg": float(np.sqrt(np.mean(np.concatenate(ang) ** 2))) if ang
            else None,
            "rows_used": int(keep.sum()), "rows_rejected": int((~keep).sum()),
            "rejected_lines": sorted(int(c.line[i]) for i in np.flatnonzero(~keep))}


def tracker_result(ident, x, r, J, start, options, run) -> Result:
    """The :class:`Result` of the solve that ended at `x` (weighted residuals `r`, `J`)."""
    model, names, nid = ident.model, list(ident.names), ident.nid
    dev = x[:nid] * ident.x_to_file
    lo, hi = model.bounds() if options.bounded else (np.full(nid, -np.inf), np.full(nid, np.inf))
    width = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    at_bound = np.minimum(dev - lo, hi - dev) < AT_BOUND_RTOL * width
    J_file = J.copy()
    J_file[:, :nid] /= ident.x_to_file
    keep = run.pop("keep")
    rss = float(r @ r)
    m_used = sum(RESIDUAL_DIM[g[0]] * int(keep[g[1]].sum()) for g in ident.groups)
    free = np.concatenate([~at_bound, np.ones(ident.nx - nid, bool)])
    ana = information.solve_figures(J_file, names, free, nid, rss, m_used)
    frames = frames_not_fixed(ident, J)
    warnings = list(ana["warnings"])
    if ident.dropped:
        warnings.insert(0, "not identified from tracker rows (the stations' frames and the "
                        "targets' offsets absorb them): " + ", ".join(ident.dropped))
    if at_bound.any():
        warnings.append("parameters at a bound (not identified by the data; the bound "
                        "decides): " + ", ".join(np.array(names)[at_bound]))
    verdict, reason = verdict_of(
        success=run["success"], status=run["status"], rank=ana["rank"],
        n_free=ana["n_parameters"], unidentifiable=information.describe_null(ana["unidentifiable"]),
        has_scale=True, bounded=options.bounded, sigma_factor=ana["sigma_posterior"],
        max_sigma_factor=options.max_sigma_factor, n_at_bound=int(at_bound.sum()),
        n_identified=nid, hints=[])
    if not frames and not run["success"] and ana["rank"] < ana["n_parameters"]:
        verdict, reason = "not identifiable", (
            f"rank {ana['rank']} of {ana['n_parameters']}: the campaign cannot tell apart "
            f"{information.describe_null(ana['unidentifiable'])} (the solve wandered along "
            "them and did not converge).")
    reason = reason.replace("IPOPT", "Levenberg-Marquardt")
    if frames:  # the cause, whether the solve converged or wandered along the free frame
        verdict, reason = "not identifiable", "; ".join(frames) + "."
    parameters = {}
    for k, n in enumerate(names):
        parameters[n] = {"nominal": model.value(n), "identified": model.value(n) + float(dev[k]),
                         "deviation": float(dev[k]),
                         "std": None if frames else ana["std"].get(n),
                         "lower": float(lo[k]) if np.isfinite(lo[k]) else None,
                         "upper": float(hi[k]) if np.isfinite(hi[k]) else None,
                         "at_bound": bool(at_bound[k]), "unit": model.unit(n)}
    solver = {**run, "bounded": options.bounded, "method": "trust-region reflective "
              "(scipy least_squares) with the compiled analytic Jacobian",
              "sigma_tracker_mm": options.sigma_tracker, "tracker_ppm": options.tracker_ppm,
              "sigma_tracker_angle_deg": options.sigma_tracker_angle,
              "max_sigma_factor": options.max_sigma_factor}
    return Result(
        success=run["success"], status=run["status"], verdict=verdict, verdict_reason=reason,
        parameters=parameters, spheres={}, residuals=_residual_stats(ident, r, options, keep),
        analysis={k: v for k, v in ana.items() if k not in ("std", "warnings", "covariance")},
        covariance={} if frames else ana["covariance"], warnings=list(dict.fromkeys(warnings)),
        solver=solver, model=model.name, campaign=ident.campaign.source, x=x.tolist(),
        instruments=instruments_of(ident, x, start))
