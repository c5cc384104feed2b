"""``symcal evaluate``: held-out figures of a model on contact or tracker rows."""

from __future__ import annotations

import json

from ._common import EXIT_OK, _warn
from ..errors import InputError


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
    if len(c.tracker_rows):
        return _evaluate_tracker(args, model, c)
    source = args.model or args.urdf
    if args.result:
        model, source = _calibrated_by(args, model), f"{source} with {args.result}"
    e = evaluate_contacts(model, c)
    from ..fit.belongs import calibration_record
    e["calibration"] = calibration_record(model, source)  # what was judged
    print(f"{'socket':<24}{'rows':>6}{'rms [mm]':>11}")
    for g, v in e["per_socket"].items():
        print(f"{g:<24}{v['rows']:>6}{v['rms_mm']:>11.4f}")
    print(f"consistency (pooled RMS of |x - mean|): {e['consistency_rms_mm']:.4f} mm over "
          f"{e['rows']} rows")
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


def _evaluate_tracker(args, model, c) -> int:
    """``symcal evaluate`` on tracker rows: the calibrated model and the result's targets."""
    from ..fit.result import result_from_json
    from ..use.tracker_eval import calibrated_for, evaluate_tracker

    if not args.result:
        raise InputError("tracker rows: give --result RESULT.json (its targets' offsets and "
                         "stations' frames) with its --model (nominal or calibrated)")
    r = result_from_json(args.result)
    if not r.instruments:
        raise InputError(f"{args.result}: not a result of tracker rows (no 'instruments')")
    e = evaluate_tracker(calibrated_for(model, r, args.model or args.urdf, args.result),
                         r.instruments, c)
    print(f"{'station':<16}{'rows':>6}{'rms [mm]':>11}{'max [mm]':>11}  frame")
    for s, v in e["per_station"].items():
        how = "fitted to these rows (a new session)" if v["refitted"] else "from the result"
        print(f"{s:<16}{v['rows']:>6}{v['rms_mm']:>11.4f}{v['max_mm']:>11.4f}  {how}")
    print(f"held-out position error: rms {e['rms_mm']:.4f} mm over {e['rows']} rows")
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
