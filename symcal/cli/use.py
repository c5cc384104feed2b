"""``symcal compensate`` and ``symcal errormap``: using a calibration."""

from __future__ import annotations

import csv
import json

import numpy as np

from ._paths import FileRoles
from ._common import EXIT_OK, _calibrated, _warn
from ..errors import InputError

EXIT_SOME_FAILED = 1


def cmd_compensate(args) -> int:
    from .._io import atomic_write
    from ..use.compensate import CONVENTIONS, angles_from_rotation, compensate
    from ..kinematics.model_toml import load_model

    nominal = load_model(args.model)
    cal, cal_name, forced = _calibrated(args, nominal)
    if args.table:
        return _table(nominal, cal, cal_name, args, forced)
    if not args.targets or not args.out:
        raise InputError("give --targets TARGETS.csv and --out COMMANDS.csv (or --table)")
    from ..use.compensate import targets_from_csv
    targets = targets_from_csv(args.targets, args.angles, nominal.n_joints)
    q_ref = None
    if args.reference:
        try:
            q_ref = np.array([float(v) for v in args.reference.split(",")])
        except ValueError:
            raise InputError(f"--reference: expected {nominal.n_joints} comma-separated angles "
                             f"in degrees, got {args.reference!r}") from None
        if len(q_ref) != nominal.n_joints:
            raise InputError(f"--reference: {len(q_ref)} angles, the model has {nominal.n_joints}")
        from ..measurements.units import check_joint_units
        slip = check_joint_units(q_ref, nominal, "--reference")
        if slip:
            _warn(slip)
    out = compensate(nominal, cal, targets, args.mode, args.branch, q_ref)
    n = nominal.n_joints
    ang_cols = list(CONVENTIONS[args.angles][0])
    covariance = {}
    if args.result:
        from ..fit.result import result_from_json
        covariance = result_from_json(args.result).covariance
    good = [r for r in out["rows"] if r["ok"]]
    if covariance and good:
        from ..use.errormap import tool_position_std_from_covariance
        std = tool_position_std_from_covariance(nominal, cal, covariance,
                                                np.array([r["q"] for r in good]))
        for r, v in zip(good, std):
            r["std_mm"] = float(v)
    header = ["line", "branch", "ok", "reason", "error_mm", "error_deg"]
    header += ["std_mm"] if covariance else []
    header += [f"q{i}" for i in range(1, n + 1)] if args.mode == "joints" else \
        ["x", "y", "z", *ang_cols]
    with atomic_write(args.out, newline="") as fh:
        note = ("joint angles [deg] with which the calibrated model reaches each target" if
                args.mode == "joints" else "corrected targets T' = FK_nominal(IK_calibrated(T)) "
                "[mm], for the controller's nominal IK")
        fh.write(f"# symcal compensate, mode {args.mode}: {note}\n")
        fh.write(f"# angles: {args.angles} ({CONVENTIONS[args.angles][1]}); nominal "
                 f"{nominal.source}; calibrated {cal_name}\n")
        if forced:
            fh.write(f"# {forced}\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for r in out["rows"]:
            std = [""] if covariance else []
            if not r["ok"]:
                w.writerow([r["line"], r["branch"] or "", 0, r["reason"], "", "", *std]
                           + [""] * (n if args.mode == "joints" else 3 + len(ang_cols)))
                continue
            vals = (list(r["q"]) if args.mode == "joints" else
                    list(r["T_out"][:3, 3]) + list(angles_from_rotation(r["T_out"][:3, :3],
                                                                        args.angles)))
            if covariance:
                std = [f"{r['std_mm']:.4g}" if np.isfinite(r["std_mm"]) else "unbounded"]
            w.writerow([r["line"], r["branch"], 1, "", f"{r['error_mm']:.3g}",
                        f"{r['error_deg']:.3g}", *std, *map(repr, map(float, vals))])
    bad = [r for r in out["rows"] if not r["ok"]]
    if bad:  # one line for all of them; each row's reason is in the CSV
        lines = ", ".join(str(r["line"]) for r in bad[:8]) + (" ..." if len(bad) > 8 else "")
        _warn(f"{args.targets}: {len(bad)} of {len(targets.T)} targets not reached (lines "
              f"{lines}; the reason of each is in {args.out}): {bad[0]['reason']}")
    print(f"wrote {args.out}: {len(out['rows']) - len(bad)} rows for "
          f"{len(targets.T)} targets ({args.mode}, branch {args.branch})"
          + (f"; {len(bad)} target(s) unreachable" if bad else ""))
    return EXIT_SOME_FAILED if bad else EXIT_OK


def _table(nominal, cal, cal_name, args, forced) -> int:
    from .._io import atomic_write
    from ..use.compensate import joint_offsets_only
    from ..kinematics.model import KINDS

    result = None
    if args.result:
        from ..fit.result import result_from_json
        result = result_from_json(args.result)
    std = {k: p.get("std") for k, p in result.parameters.items()} if result else {}
    dev = cal.nominal - nominal.nominal
    dev[:, [0, 3, 4]] = (dev[:, [0, 3, 4]] + 180.0) % 360.0 - 180.0
    units = {"theta": "deg", "d": "mm", "a": "mm", "alpha": "deg", "beta": "deg"}
    lines = ["| joint | " + " | ".join(f"{k} [{units[k]}]" for k in KINDS) + " |",
             "|---|" + "---|" * len(KINDS)]

    def cell(name, v):
        if not abs(v) > 0:
            return "-"
        s = std.get(name, 0.0)
        return f"{v:+.5f}" + (" ?" if s is None or abs(v) <= 2 * s else "")

    for i in range(nominal.n_joints + 1):
        label = str(i + 1) if i < nominal.n_joints else f"{i + 1} (tool)"
        lines.append(f"| {label} | " + " | ".join(
            cell(f"{k}{i + 1}", v) for k, v in zip(KINDS, dev[i])) + " |")
    if any(c.endswith(" ?") for c in lines[-1 - nominal.n_joints:] for c in c.split(" | ")):
        lines += ["", "?: within 2 std of 0 (or not identifiable): the data do not determine "
                  "this entry on its own (the full model holds it with the others)"]
    if cal.terms:
        lines += ["", "Joint-error terms (not in the MDH table; a controller needs the full "
                  "model, or `symcal urdf export`'s joint_errors.yaml):", "",
                  "| term | value | unit |", "|---|---|---|"]
        lines += [f"| {k} | {v:+.6g} | {cal.unit(k)} |" for k, v in cal.terms.items()]
    off = joint_offsets_only(nominal, cal, covariance=result.covariance if result else None)
    lines += ["", "Joint-zero offsets alone (for controllers that accept only these):", "",
              "| joint | offset [deg] | std [deg] |", "|---|---|---|"]
    for k, v in off["offsets_deg"].items():
        s = off["std_deg"][k]
        lines.append(f"| {k[5:]} | {v:+.5f} | {s:.3g} |" if k not in off["undetermined"] else
                     f"| {k[5:]} | not determined: leave 0 (fit {off['fitted_deg'][k]:+.3g}) | "
                     f"{s:.3g} |")
    if off["undetermined"]:
        lines += ["", "Not determined: " + ", ".join(off["undetermined"]) + " (within 2 std "
                  "of 0, or known no better than the model's bound on a zero offset: the joint "
                  "barely moves the tool, or the calibration does not fix it); do not apply "
                  "them; the other offsets are fitted without them."]
    lines += ["", f"Tool-position error against the calibrated model over {off['n_poses']} "
              "random configurations: nominal "
              f"{off['nominal_mean_mm']:.4f} mm mean ({off['nominal_max_mm']:.4f} max), joint "
              f"offsets alone {off['offsets_mean_mm']:.4f} mm ({off['offsets_max_mm']:.4f}), "
              "full model 0."]
    if forced:
        lines.insert(0, forced + "\n")
    text = "\n".join(lines)
    print(text)
    if args.out:
        with atomic_write(args.out) as fh:
            fh.write(text + "\n")
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump({"deviations": {f"{k}{i + 1}": float(dev[i, j])
                                      for i in range(len(dev)) for j, k in enumerate(KINDS)},
                       "joint_offsets": off}, fh, indent=2)
    written = [p for p in (args.out, args.json) if p]
    if written:
        print("wrote " + " and ".join(written))
    return EXIT_OK


def _check_truth_of_calibrated(cal_path, truth, truth_path) -> None:
    """``--calibrated CAL.toml --truth T.json``: CAL's first line names its campaign and
    result (:func:`~symcal.cli._common.calibrated_from`); an InputError (naming the files)
    when the result is still there and the truth is not of its campaign, or when the truth
    names another campaign file. Nothing to check in a model file symcal's solve did not
    write, or a truth without its campaign."""
    from pathlib import Path

    from ..fit.belongs import check_truth_campaign
    from ..fit.result import result_from_json
    from ._common import calibrated_from

    made = calibrated_from(cal_path)
    if made is None or not truth.campaign:
        return
    data, result = made
    if result is not None:
        try:
            r = result_from_json(result)
        except InputError:
            r = None
        if r is not None:
            check_truth_campaign(r, truth, f"{cal_path} (result {result})", truth_path)
            return
    other = truth.campaign.get("path")
    if other and Path(other).name != Path(data).name:
        raise InputError(f"truth {truth_path} is not the truth of {data}, which {cal_path} was "
                         f"calibrated from (it is the truth of {other}): give the truth of "
                         "that campaign")


def cmd_errormap(args) -> int:
    from .._io import atomic_write
    from ..use.errormap import error_map
    from ..kinematics.model_toml import load_model
    from ..sim.truth import truth_from_json

    nominal = load_model(args.model)
    cal, _, _ = _calibrated(args, nominal)
    truth = None
    if args.truth:
        from ..fit.belongs import check_truth, check_truth_campaign
        from ..fit.result import result_from_json
        t = truth_from_json(args.truth)
        check_truth(nominal, t, args.model, args.truth)
        if args.result:
            check_truth_campaign(result_from_json(args.result), t, args.result, args.truth)
        else:
            _check_truth_of_calibrated(args.calibrated, t, args.truth)
        truth = nominal.with_deviations(t.deviations)
    covariance = None
    if args.uncertainty:
        if not args.result:
            raise InputError("--uncertainty needs --result (the covariance is in the result JSON)")
        from ..fit.result import result_from_json
        covariance = result_from_json(args.result).covariance
        if not covariance:
            raise InputError(f"--result {args.result}: no covariance in it (written by an "
                             "older symcal: solve again)")
    m = error_map(nominal, cal, truth, n_grid=args.grid, seed=args.seed, covariance=covariance)
    s = m["summary"]
    print(f"nominal against calibrated over {s['n']} random configurations: position "
          f"{s['nominal_mean_mm']:.4f} mm mean, {s['nominal_max_mm']:.4f} max; orientation "
          f"{s['nominal_mean_deg']:.4f} deg mean")
    if truth is not None:
        print(f"calibrated against the truth: position {s['residual_mean_mm']:.4f} mm mean, "
              f"{s['residual_max_mm']:.4f} max")
    if covariance:
        if np.isfinite(s["std_mean_mm"]):
            print(f"predicted std of the calibrated tool position: {s['std_mean_mm']:.4f} mm "
                  f"mean, {s['std_max_mm']:.4f} max (from the result's covariance)")
        else:
            print("predicted std of the calibrated tool position: unbounded (the result has "
                  "an unidentifiable direction)")
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump(m, fh, indent=1)
        print(f"wrote {args.json}")
    if args.plot:
        from ..plots import errormap_figure
        errormap_figure(m, args.plot)
        print(f"wrote {args.plot}")
    return EXIT_OK


def add_parsers(sub) -> None:
    from ..use.compensate import CONVENTIONS

    s = sub.add_parser("compensate", help="joint commands or corrected Cartesian targets for a "
                                          "controller that knows only its nominal model")
    s.add_argument("--model", required=True, help="the nominal model (the controller's)")
    s.add_argument("--calibrated", help="the calibrated model TOML")
    s.add_argument("--result", help="or a result JSON of symcal solve")
    s.add_argument("--force", action="store_true", help="use a result that is not 'calibrated'")
    s.add_argument("--targets", help="CSV x,y,z,<angles>[,q1..qn] in the base frame [mm, deg]")
    s.add_argument("--out", help="commands CSV (or, with --table, the table as Markdown)")
    s.add_argument("--mode", choices=("joints", "cartesian"), default="joints")
    s.add_argument("--branch", default="nearest",
                   help="nearest (default), all, or a branch label such as front-up-noflip")
    s.add_argument("--reference", metavar="q1,..,qn", help="configuration [deg] the first "
                   "target's branch is chosen near (default: the home pose, all zeros)")
    s.add_argument("--angles", choices=tuple(CONVENTIONS), default="rpy",
                   help="angle convention of the targets and the output (default rpy)")
    s.add_argument("--table", action="store_true",
                   help="print the deviations (the paper's Table 2 layout) and the best joint "
                        "offsets alone, with the error they leave")
    s.add_argument("--json", help="with --table: the figures as JSON")
    s.set_defaults(func=cmd_compensate,
                    files=FileRoles(inputs=("model", "calibrated", "result", "targets"),
                                    outputs=("out", "json")))

    s = sub.add_parser("errormap", help="position and orientation error of the nominal model "
                                        "against the calibrated one over the workspace")
    s.add_argument("--model", required=True)
    s.add_argument("--calibrated")
    s.add_argument("--result")
    s.add_argument("--force", action="store_true")
    s.add_argument("--truth", help="truth JSON: also the residual error of the calibrated model")
    s.add_argument("--grid", type=int, default=None,
                   help="cells per plane axis (default: about 40 configurations a cell, at "
                        "most 25)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--plot", help="heat maps on planes and histograms (PNG)")
    s.add_argument("--json")
    s.add_argument("--uncertainty", action="store_true",
                   help="also map the predicted std of the calibrated tool position [mm], from "
                        "the covariance in --result")
    s.set_defaults(func=cmd_errormap,
                    files=FileRoles(inputs=("model", "calibrated", "result", "truth"),
                                    outputs=("json",),
                                    plots=("plot",)))
