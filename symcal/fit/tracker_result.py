"""The tracker rows' part of a :class:`Result`: stations, targets, what is not fixed.

Beyond the verdict's rank test, every station must be fixed by its own rows
(its 6 columns of full rank) and every target by its rows: otherwise the
verdict is ``not identifiable`` and names the station's frame or the target,
not a wrong transform.
"""

from __future__ import annotations

import numpy as np

from .tracker_layout import RESIDUAL_DIM, STATION_DIM, TARGET_DIM, row_sigmas

__all__ = ["instruments_of", "frames_not_fixed", "tracker_residual_stats", "tracker_part",
           "with_tracker", "FRAME_RTOL"]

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


def instruments_of(tl, x, start) -> dict:
    """Stations (instrument <- base) and targets (offset in the flange frame) at decision
    vector `x` (increments from `start`) of the :class:`TrackerLayout` `tl`."""
    from ..measurements.tracker import quaternion_from_rotation

    stations = {}
    for s in tl.stations:
        j = tl.station_cols[s]
        R0, t0 = start["stations"][s]
        R = R0 @ _rxyz(1e-3 * x[j:j + 3])
        stations[s] = {"rotation": R.tolist(), "rotation_vector_deg": _rotvec_deg(R),
                       "translation_mm": (t0 + x[j + 3:j + 6]).tolist()}
    targets = {}
    for t in tl.targets:
        j = tl.target_cols[t]
        entry = {"kind": tl.target_kind[t],
                 "offset_mm": (start["targets"][t][0] + x[j:j + 3]).tolist()}
        if tl.target_kind[t] == "tracker_pose":
            O = start["targets"][t][1] @ _rxyz(1e-3 * x[j + 3:j + 6])
            entry["rotation"] = O.tolist()
            entry["quaternion"] = quaternion_from_rotation(O).tolist()
        targets[t] = entry
    return {"frame": "each station: instrument <- base (p_instrument = R p_base + t)",
            "stations": stations, "targets": targets}


def frames_not_fixed(tl, J) -> list:
    """Sentences naming every station or target that its own rows do not fix."""
    out = []
    blocks = [(f"station {s!r}: its frame (the instrument <- base transform, 6 unknowns)",
               tl.station_cols[s], STATION_DIM, [g for g in tl.groups if g[2] == s])
              for s in tl.stations]
    blocks += [(f"target {t!r}: its offset on the flange ({TARGET_DIM[tl.target_kind[t]]} "
                "unknowns)", tl.target_cols[t], TARGET_DIM[tl.target_kind[t]],
                [g for g in tl.groups if g[3] == t]) for t in tl.targets]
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


def tracker_residual_stats(tl, r, options, keep) -> dict:
    """RMS of the kept tracker rows: 3-D position [mm] and orientation [deg] (`r`: the
    stacked weighted residuals of the problem)."""
    pos, ang = [], []
    for kind, rows, *_ , r0 in tl.groups:
        k = RESIDUAL_DIM[kind]
        block = r[r0:r0 + k * len(rows)].reshape(len(rows), k)[keep[rows]]
        sig = row_sigmas(tl.campaign.xyz[rows][keep[rows]], options)
        pos.append(np.linalg.norm(block[:, :3], axis=1) * sig)
        if k == 6:
            ang.append(np.degrees(np.linalg.norm(block[:, 3:], axis=1)
                                  * np.radians(options.sigma_tracker_angle)))
    pos = np.concatenate(pos)
    return {"tracker_rms_mm": float(np.sqrt(np.mean(pos ** 2))) if len(pos) else None,
            "tracker_angle_rms_deg": float(np.sqrt(np.mean(np.concatenate(ang) ** 2))) if ang
            else None}


def tracker_part(tl, x, data, J, res_w, keep, options) -> dict:
    """What a result says of its tracker rows: ``residuals`` (their RMS), ``frames`` (the
    stations and targets their rows do not fix) and ``instruments`` (stations, targets)."""
    r = np.zeros(tl.row0 + tl.n_residuals)
    r[tl.row0:] = res_w["tracker"]
    return {"residuals": tracker_residual_stats(tl, r, options, keep),
            "frames": frames_not_fixed(tl, J),
            "instruments": instruments_of(tl, x, data["T0"])}


def with_tracker(result, tracker: dict, dropped, options):
    """`result` with what its tracker rows add (:func:`tracker_part`): their RMS, the
    instruments, their sigmas, the parameters left out; and the verdict ``not identifiable``
    naming every station or target its rows do not fix (the cause, whether the solve
    converged or wandered along the free frame), without standard deviations."""
    from dataclasses import replace

    residuals = {**result.residuals, **tracker["residuals"]}
    warnings = list(result.warnings)
    if dropped:
        warnings.insert(0, "not identified from tracker rows (the stations' frames and the "
                        "targets' offsets absorb them): " + ", ".join(dropped))
    solver = {**result.solver, "sigma_tracker_mm": options.sigma_tracker,
              "tracker_ppm": options.tracker_ppm,
              "sigma_tracker_angle_deg": options.sigma_tracker_angle}
    out = replace(result, residuals=residuals, warnings=warnings, solver=solver,
                  instruments=tracker["instruments"])
    if not tracker["frames"]:
        return out
    parameters = {n: {**e, "std": None} for n, e in result.parameters.items()}
    return replace(out, verdict="not identifiable",
                   verdict_reason="; ".join(tracker["frames"]) + ".", parameters=parameters,
                   covariance={})
