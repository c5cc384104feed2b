"""``symcal evaluate``: held-out figures of a model on contact or tracker rows."""

from __future__ import annotations

import json

from ._common import EXIT_OK, _warn
from ..errors import InputError


#: A station whose rows sit this many times closer to a frame of their own than to the
#: result's frame of that station: the instrument moved. A calibration's held-out error
#: in its own frame is its prediction error plus the noise (about as large as the frame's
#: own fit, a few tens of percent more); a moved instrument adds the move itself.
MOVED_RATIO = 10.0


def cmd_evaluate(args) -> int:
    from ..measurements.campaign_csv import campaign_from_csv
    from ..use.evaluate import evaluate_contacts
    from ..kinematics.model_toml import load_model

    if args.model is not None and args.urdf is not None:
        raise InputError("give only one of --model MODEL.toml and --urdf ROBOT.urdf")
    if args.model is None and args.urdf is None:
        raise InputError("give --model MODEL.toml or --urdf ROBOT.urdf (with --tip)")
    if args.urdf:
        from ..robots.urdf import model_from_urdf
        from .real import _urdf
        model, _ = model_from_urdf(_urdf(args), args.tip, args.base, tool="point")
    else:
        model = load_model(args.model)
    c = campaign_from_csv(args.data, n_joints=model.n_joints)
    seen = _rows_solved_on(args, c)
    if len(c.tracker_rows):
        return _evaluate_tracker(args, model, c, seen)
    source = args.model or args.urdf
    if args.result:
        model, source = _calibrated_by(args, model), f"{source} with {args.result}"
    e = evaluate_contacts(model, c)
    from ..fit.belongs import calibration_record
    e["calibration"] = calibration_record(model, source)  # what was judged
    _mark_in_sample(e, seen, c, args)
    print(f"{'socket':<24}{'rows':>6}{'rms [mm]':>11}")
    for g, v in e["per_socket"].items():
        print(f"{g:<24}{v['rows']:>6}{v['rms_mm']:>11.4f}")
    print(f"consistency (pooled RMS of |x - mean|): {e['consistency_rms_mm']:.4f} mm over "
          f"{e['rows']} rows" + ("" if e["held_out"] is not False else
                                 " (in-sample: not held-out)"))
    for g, v in e["spacing"].items():
        print(f"spacing error {g}: {v:.4f} mm")
    if e["spacing_mean_mm"] is not None:
        print(f"mean spacing error: {e['spacing_mean_mm']:.4f} mm")
    return _write_figures(args.json, e)


def _write_figures(path, figures: dict) -> int:
    """``evaluate --json``: the figures written (when asked for); the exit code."""
    if path:
        from .._io import atomic_write

        with atomic_write(path) as fh:
            json.dump(figures, fh, indent=2)
        print(f"wrote {path}")
    return EXIT_OK


def _row_keys(c) -> list:
    """One key per measurement row of campaign `c` (its kind, group, joints and reading, to
    1e-6), to find the rows two campaigns share."""
    import numpy as np

    rows = np.flatnonzero(c.kind != "spacing")
    q = np.round(np.nan_to_num(np.asarray(c.q, float)[rows], nan=1e300), 6)
    xyz = np.round(np.nan_to_num(np.asarray(c.xyz, float)[rows], nan=1e300), 6)
    return [(str(c.kind[i]), str(c.group[i]), *a, *b) for i, a, b in zip(rows, q, xyz)]


def _rows_solved_on(args, c) -> int | None:
    """How many of `c`'s measurement rows the ``--result`` was solved on: all when `--data`
    is the file it records (its sha256), else those shared with that file where it still
    is (found and unchanged); None when that cannot be told (no result, no record, the file
    gone)."""
    from pathlib import Path

    from .._io import file_sha256
    from ..fit.result import result_from_json
    from ..measurements.campaign_csv import campaign_from_csv

    from ._common import calibrated_from

    result = args.result
    if not result and args.model:  # a calibrated model names the result it came from
        made = calibrated_from(args.model)
        result = made[1] if made else None
    if not result:
        return None
    try:
        rec = (result_from_json(result).provenance.get("files") or {}).get("data") or {}
    except InputError:
        return None
    sha = rec.get("sha256") if isinstance(rec, dict) else None
    if not sha:
        return None
    mine = _row_keys(c)
    if file_sha256(args.data) == sha:
        return len(mine)
    name = str(rec.get("path") or "")
    for where in (Path(name), Path(result).parent / name):
        if name and where.is_file() and file_sha256(where) == sha:
            try:
                train = set(_row_keys(campaign_from_csv(where)))
            except InputError:
                return None
            return sum(k in train for k in mine)
    return None


def _mark_in_sample(e: dict, seen, c, args) -> None:
    """Record in the figures `e` whether they are held-out (``held_out``: True, False, or
    None when it cannot be told; ``rows_solved_on``), and warn when they are not."""
    e["data"] = {"path": str(args.data)}
    e["rows_solved_on"] = seen
    e["held_out"] = None if seen is None else seen == 0
    if seen:
        n = int((c.kind != "spacing").sum())
        by = args.result or f"{args.model} (its result)"
        _warn(f"{seen} of the {n} rows of {args.data} are rows {by} was solved on: "
              "these figures are in-sample, not held-out (evaluate on rows split off before "
              "the solve: symcal split)")


def _evaluate_tracker(args, model, c, seen=None) -> int:
    """``symcal evaluate`` on tracker rows: the calibrated model and the result's targets."""
    from ..fit.result import result_from_json
    from ..use.tracker_eval import calibrated_for, evaluate_tracker

    if not args.result:
        raise InputError("tracker rows: give --result RESULT.json (its targets' offsets and "
                         "stations' frames) with its --model (nominal or calibrated)")
    r = result_from_json(args.result)
    if not r.instruments:
        raise InputError(f"{args.result}: not a result of tracker rows (no 'instruments')")
    from ..fit.belongs import calibration_record

    cal = calibrated_for(model, r, args.model or args.urdf, args.result)
    e = evaluate_tracker(cal, r.instruments, c)
    e["calibration"] = calibration_record(cal, f"{args.model or args.urdf} with {args.result}")
    _mark_in_sample(e, seen, c, args)
    print(f"{'station':<16}{'rows':>6}{'rms [mm]':>11}{'max [mm]':>11}  frame")
    for s, v in e["per_station"].items():
        how = "fitted to these rows (a new session)" if v["refitted"] else "from the result"
        print(f"{s:<16}{v['rows']:>6}{v['rms_mm']:>11.4f}{v['max_mm']:>11.4f}  {how}")
        own = v.get("own_frame_rms_mm")
        if own is not None and v["rms_mm"] > MOVED_RATIO * max(own, 1e-3):
            _warn(f"station {s}: its rows are {v['rms_mm']:.4g} mm RMS from {args.result}'s "
                  f"frame of {s}, and {own:.4g} mm from a frame of their own: the instrument "
                  f"moved (a new session under the name {s}?); import it under a new --station "
                  "name, and evaluate fits its frame")
    what = "held-out" if e["held_out"] is not False else "in-sample (not held-out)"
    print(f"{what} position error: rms {e['rms_mm']:.4f} mm over {e['rows']} rows")
    return _write_figures(args.json, e)


def _calibrated_by(args, model):
    """``--result`` on contact rows: the calibrated model, from the nominal model the result
    was solved on (its deviations applied) or from its calibrated model (as given)."""
    from ..fit.belongs import model_of_result
    from ..fit.result import result_from_json
    from ..use.tracker_eval import calibrated_for

    r = result_from_json(args.result)
    src = args.model or args.urdf
    if not r.calibrated:
        _warn(f"{args.result}: verdict {r.verdict!r}, not a calibration; evaluating it anyway")
    try:
        return model_of_result(r, model, args.result, src).with_deviations(r.deviations())
    except InputError:
        return calibrated_for(model, r, src, args.result)  # the calibrated model, or refused
