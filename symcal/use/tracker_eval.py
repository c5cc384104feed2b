"""Held-out evaluation of a tracker calibration: predicted against measured target positions.

A row no fit has seen is predicted from a model (the identified one, or the
truth), the station's frame and the target's offset (a result's
``instruments``, or the truth's), and compared with what the instrument
measured: the 3-D position error [mm]. The truth's own error on the same rows
is the noise floor a calibration is judged against.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..kinematics.chain import Chain

__all__ = ["calibrated_for", "tracker_position_errors", "instruments_from_truth", "evaluate_tracker"]


def instruments_from_truth(truth) -> dict:
    """The ``instruments`` table (stations, targets) of a simulated campaign's truth."""
    s = truth.settings
    return {"stations": s["stations"], "targets": s["targets"]}


def tracker_position_errors(model, instruments: dict, campaign, p_file=None) -> np.ndarray:
    """The 3-D error [mm] of every tracker row's predicted target position.

    Parameters
    ----------
    model : RobotModel
        The kinematics to predict with (``p_file`` overrides its nominal vector).
    instruments : dict
        ``stations`` (``rotation`` 3x3 and ``translation_mm``: instrument <- base) and
        ``targets`` (``offset_mm`` in the flange frame), as a result or a truth gives them.
    campaign : Campaign

    Returns
    -------
    ndarray, shape (n_tracker_rows,), [mm]
    """
    rows = campaign.tracker_rows
    station, target = campaign.station_target(rows)
    for name, table in ((station, "stations"), (target, "targets")):
        missing = sorted(set(name) - set(instruments.get(table, {})))
        if missing:
            raise InputError(f"{campaign.source}: no {table[:-1]} {', '.join(missing)} in the "
                             "result: it was not solved on this instrument's rows")
    T = Chain(model).flange_pose(campaign.q[rows], p_file)
    R = np.array([instruments["stations"][s]["rotation"] for s in station], float)
    t = np.array([instruments["stations"][s]["translation_mm"] for s in station], float)
    o = np.array([instruments["targets"][g]["offset_mm"] for g in target], float)
    P = np.einsum("nij,nj->ni", T[:, :3, :3], o) + T[:, :3, 3]
    pred = np.einsum("nij,nj->ni", R, P) + t
    return np.linalg.norm(pred - campaign.xyz[rows], axis=1)


def calibrated_for(model, result, model_path, result_path):
    """The calibrated model a tracker result's targets and stations belong to: `model` as
    given when it holds the result's identified values (``solve --model-out``), `model` with
    the result's deviations when it holds their nominal ones (the model it was solved on);
    anything else is an :class:`InputError` naming both files (its targets' offsets were
    fitted with the identified arm: judged on another, they are wrong)."""
    names = [n for n in result.parameters if n in set(model.parameter_names)]
    if len(names) < len(result.parameters):
        raise InputError(f"{result_path}: solved on another model than {model_path} (it has "
                         "parameters the model does not)")
    have = np.array([model.value(n) for n in names])
    for key in ("identified", "nominal"):
        want = np.array([float(result.parameters[n][key]) for n in names])
        d = np.abs(have - want)
        d = np.where([model.is_angle(n) for n in names], np.abs((d + 180.0) % 360.0 - 180.0), d)
        if d.size == 0 or d.max() <= 1e-6:
            return model if key == "identified" else model.with_deviations(result.deviations())
    raise InputError(f"{model_path}: neither the model {result_path} was solved on nor its "
                     "calibrated model (solve --model-out): its values differ from both")


def evaluate_tracker(model, instruments: dict, campaign, p_file=None) -> dict:
    """Held-out figures of tracker rows, per station: rms 3-D error [mm].

    A station the result does not know (a session no fit has seen: the instrument
    moved) gets its frame from its own rows, by the closed-form rigid fit (Kabsch) of
    the predicted target positions onto the measured ones, the robot and the targets
    held as identified: only its 6 unknowns are fitted, and ``refitted`` says so. A station
    the result knows also gets that fit's RMS (``own_frame_rms_mm``): far below the error
    in the result's frame, the instrument moved (a new session under an old name).
    """
    from ..measurements.tracker import kabsch

    rows = campaign.tracker_rows
    station, target = campaign.station_target(rows)
    missing = sorted(set(target) - set(instruments.get("targets", {})))
    if missing:
        raise InputError(f"{campaign.source}: no target {', '.join(missing)} in the result: "
                         "its offset on the flange was never identified")
    T = Chain(model).flange_pose(campaign.q[rows], p_file)
    o = np.array([instruments["targets"][g]["offset_mm"] for g in target], float)
    P = np.einsum("nij,nj->ni", T[:, :3, :3], o) + T[:, :3, 3]
    out, sq = {}, []
    for s in dict.fromkeys(station):
        sel = station == s
        P_s, X_s = P[sel], campaign.xyz[rows[sel]]
        own = kabsch(P_s, X_s) if sel.sum() >= 3 else None  # the rows' own frame
        known = s in instruments.get("stations", {})
        if known:
            frame = (np.array(instruments["stations"][s]["rotation"], float),
                     np.array(instruments["stations"][s]["translation_mm"], float))
        elif own is not None:
            frame = own
        else:
            raise InputError(f"{campaign.source}: station {s!r} is not in the result and has "
                             f"{int(sel.sum())} row(s): its frame needs at least 3")
        e = _frame_errors(P_s, X_s, *frame)
        sq.append(e ** 2)
        out[str(s)] = {"rows": int(sel.sum()), "rms_mm": float(np.sqrt(np.mean(e ** 2))),
                       "max_mm": float(e.max()), "refitted": not known}
        if known and own is not None:  # did the instrument move?
            out[str(s)]["own_frame_rms_mm"] = float(np.sqrt(np.mean(
                _frame_errors(P_s, X_s, *own) ** 2)))
    return {"per_station": out, "rows": int(len(rows)),
            "rms_mm": float(np.sqrt(np.mean(np.concatenate(sq))))}


def _frame_errors(P, X, R, t) -> np.ndarray:
    """|R P + t - X| per row [mm]: predicted positions `P` in a station frame (R, t) against
    the measured `X`."""
    return np.linalg.norm(P @ R.T + t - X, axis=1)
