"""The ``symcal`` command: thin wrappers that parse arguments and call the library.

Exit status: 0 on success, 1 when a solve did not converge (its result is
still written, with ``success: false``) or when ``measure`` could not measure
some image (the others are still written), 2 for bad input (one line on
stderr, no traceback, no output written).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from ._paths import FileRoles, check_files
from ..measurements.units import check_cli_units
from ..errors import InputError, SymcalError

from ._common import _finish_help
from ._common import EXIT_INPUT, EXIT_NOT_CONVERGED, EXIT_OK, _floats, _warn  # noqa: F401


# -- simulate ----------------------------------------------------------------------
def _deviations(args, model):
    from ..sim.simulate import deviations_from_file, paper_deviations, random_deviations
    import numpy as np

    if args.deviations == "paper":
        devs = paper_deviations()
    elif args.deviations == "random":
        devs = random_deviations(model, np.random.default_rng(args.seed + 7919))
    else:
        devs = deviations_from_file(args.deviations)
    for name in devs:
        if name not in model.parameter_names:
            raise InputError(f"deviation {name!r} is not a parameter of {model.name} (its "
                             f"parameters: {' '.join(model.parameter_names)})")
    return devs


def cmd_simulate(args) -> int:
    from ..measurements.campaign import campaign_to_csv
    from ..kinematics.model import load_model
    from ..sim.simulate import SimulationSettings, simulate_campaign, truth_to_json

    model = load_model(args.model)
    if args.kind == "contact":
        return _simulate_contact(args, model)
    if args.from_plan:
        return _simulate_from_plan(args, model)
    settings = SimulationSettings(
        n_spheres=args.spheres, poses_per_sphere=args.poses_per_sphere,
        standoffs=_floats(args.standoffs, "--standoffs"), sigma=args.sigma,
        sigma_z=args.sigma_z, n_pairs=args.pairs, branches=args.branches, seed=args.seed)
    if args.spheres == 0:
        _warn("--spheres 0: no point constraints; distance pairs alone leave most parameters "
              "unidentifiable (run symcal analyze on the result)")
    elif args.pairs == 0:
        _warn("--pairs 0: no distance constraint; the global length scale will not be "
              "identifiable (the paper's Fig. 8)")
    campaign, truth = simulate_campaign(model, _deviations(args, model), settings)
    campaign_to_csv(campaign, args.out)
    truth_to_json(truth, args.truth)
    n_point = int((campaign.kind == "point").sum())
    print(f"wrote {args.out}: {n_point} point rows on {len(campaign.sphere_groups)} spheres, "
          f"{len(campaign.distance_pairs)} distance pairs; truth in {args.truth}")
    return EXIT_OK


def _simulate_from_plan(args, model) -> int:
    """Measurements for a plan of `symcal plan`, on a true robot."""
    import numpy as np

    from ..measurements.campaign import campaign_from_csv, campaign_to_csv
    from ..sim.simulate import measurements_for_plan, truth_to_json

    plan = campaign_from_csv(args.from_plan, model.n_joints)
    campaign, truth = measurements_for_plan(model, plan, _deviations(args, model), args.sigma,
                                            args.sigma_z, np.random.default_rng(args.seed))
    campaign_to_csv(campaign, args.out, comments=[
        f"simulated measurements of the plan {args.from_plan}: {model.name}, sigma "
        f"{args.sigma} mm, sigma_z {args.sigma_z} mm, seed {args.seed}"])
    truth_to_json(truth, args.truth)
    print(f"wrote {args.out}: the {plan.n_rows} rows of {args.from_plan} measured on the true "
          f"robot; truth in {args.truth}")
    return EXIT_OK


def _simulate_contact(args, model) -> int:
    """Ball-in-socket data of any revolute chain (numerical IK), with known truth."""
    import numpy as np

    from ..measurements.campaign import campaign_to_csv
    from ..sim.simulate import Truth, truth_to_json
    from ..analysis.selection import synthetic_contact_campaign

    if args.deviations == "paper":
        args.deviations = "random" if model.n_joints != 6 or "Staubli" not in model.name \
            else "paper"
    devs = _deviations(args, model)
    if args.spheres < 2:
        raise InputError("--kind contact: --spheres counts plate positions (two sockets "
                         "each); give at least 2")
    campaign, sockets = synthetic_contact_campaign(
        model.with_deviations(devs), n_positions=args.spheres, rows=args.poses_per_sphere,
        spacing=args.spacing, seed=args.seed, sigma=args.sigma, return_sockets=True)
    campaign_to_csv(campaign, args.out, comments=[
        f"simulated by symcal: {model.name}, {args.spheres} plates x 2 sockets, "
        f"seating noise {args.sigma} mm, spacing {args.spacing} mm, seed {args.seed}"])
    truth_to_json(Truth(model.name, {k: float(v) for k, v in devs.items()}, sockets,
                        {"kind": "contact", "sigma": args.sigma, "seed": args.seed}), args.truth)
    n = int(np.sum(campaign.kind == "contact"))
    print(f"wrote {args.out}: {n} contact rows in {len(campaign.contact_groups)} sockets, "
          f"{len(campaign.spacing_rows)} spacings; truth in {args.truth}")
    return EXIT_OK


# -- solve -------------------------------------------------------------------------
def _solve_model(args):
    from ..kinematics.model import bounds_from_specs, bounds_from_toml, load_model

    model = load_model(args.model)
    if args.bounds:
        model = bounds_from_toml(args.bounds, model)
    if args.bound:
        model = model.with_bounds(bounds_from_specs(args.bound, model))
    return model


def format_parameter_table(result, truth: dict | None = None) -> str:
    rows = [f"{'parameter':<10}{'nominal':>11}{'deviation':>12}{'std':>10}"
            + (f"{'true':>11}{'error/std':>11}" if truth else "") + "  unit  note"]
    for name, p in result.parameters.items():
        std = p["std"]
        line = (f"{name:<10}{p['nominal']:>11.4f}{p['deviation']:>+12.5f}"
                f"{(f'{std:.5f}' if std is not None else 'n/a'):>10}")
        if truth:
            t = truth.get(name, 0.0)
            z = (p["deviation"] - t) / std if std else float("nan")
            line += f"{t:>+11.5f}{z:>+11.2f}"
        line += f"  {p['unit']:<4}  {'AT BOUND' if p['at_bound'] else ''}"
        rows.append(line.rstrip())
    return "\n".join(rows)


def _summary(result) -> str:
    r, a, s = result.residuals, result.analysis, result.solver
    parts = [f"success: {result.success} ({result.status}), {s['iterations']} iterations, "
             f"solve {s['solve_time_s']:.3f} s (build {s['build_time_s']:.3f} s)"]
    rms = ", ".join(f"{k} {r[k + '_rms_mm']:.4f} mm" for k in ("point", "distance", "contact",
                                                                 "spacing")
                    if r.get(k + "_rms_mm") is not None)
    parts.append(f"residual rms: {rms}; rows used {r['rows_used']}, rejected {r['rows_rejected']}"
                 + (f" (lines {', '.join(map(str, r['rejected_lines']))})" if r['rejected_lines'] else ""))
    if a["n_parameters"]:
        parts.append(f"rank {a['rank']} of {a['n_parameters']}, condition number "
                     f"{a['condition_number']:.3g}, posterior sigma factor "
                     f"{a['sigma_posterior']:.3f}")
    else:
        parts.append("every identified parameter is held by a bound: no rank or condition "
                     f"number to report; posterior sigma factor {a['sigma_posterior']:.3f}")
    prior = s.get("prior")
    if prior and prior.get("method") == "evidence":
        scales = ", ".join(f"{k.rsplit('_', 1)[0]} {v:.3g} {k.rsplit('_', 1)[1]}"
                           for k, v in prior["scale"].items())
        parts.append(f"prior sd: {scales}, chosen by the evidence (empirical Bayes) in "
                     f"{prior['iterations']} solves" + ("" if prior["converged"] else
                                                        " (not converged)"))
    elif prior:
        parts.append("prior sd: as declared in the model file (--prior fixed)")
    parts.append(f"verdict: {result.verdict}: {result.verdict_reason}")
    return "\n".join(parts)


def _write_calibrated(model, result, path, header: str, force: bool) -> bool:
    """Write the calibrated model only for the verdict ``calibrated``, or with --force."""
    from ..kinematics.model import model_to_toml

    if path is None:
        return False
    if not result.calibrated and not force:
        _warn(f"verdict {result.verdict!r}: no calibrated model written to {path} "
              "(--force writes it anyway)")
        return False
    if not result.calibrated:
        header = (f"FORCED: the verdict of this solve is {result.verdict!r}, not a calibration: "
                  f"{result.verdict_reason}\n" + header)
        _warn(f"--force: writing {path} although the verdict is {result.verdict!r}")
    model_to_toml(model.with_deviations(result.deviations(), name=f"{model.name} (calibrated)"),
                  path, header=header)
    return True


def _sigma_or_auto(text: str):
    """``auto`` or a positive number [mm] (argparse type of ``--sigma-contact``)."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'auto' or a number in mm, got {text!r}")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def _contact_sigma_options(args) -> dict:
    """SolveOptions fields of ``--sigma-contact`` and ``--max-sigma-contact``."""
    if args.sigma_contact == "auto":
        return {"estimate_sigma_contact": True, "max_sigma_contact": args.max_sigma_contact}
    return {"estimate_sigma_contact": False, "sigma_contact": args.sigma_contact}


def cmd_solve(args) -> int:
    from ..measurements.campaign import campaign_from_csv
    from ..fit.identify import Identification, SolveOptions

    model = _solve_model(args)
    campaign = campaign_from_csv(args.data, n_joints=model.n_joints)
    options = SolveOptions(sigma_point=args.sigma, sigma_distance=args.sigma_distance,
                           bounded=not args.no_bounds, reject_outliers=not args.no_reject,
                           hessian=args.hessian, max_sigma_factor=args.max_sigma_factor,
                           sigma_spacing=args.sigma_spacing, prior=args.prior,
                           **_contact_sigma_options(args))
    problem = Identification(model, campaign)
    result = problem.solve(options)
    result.to_json(args.out)
    if args.plot:
        from ..plots import solve_figure
        sigma_c = result.solver["sigma_contact_mm"]  # the sigma used (perhaps estimated)
        r = problem.weighted_residuals(result.x, options=replace(options, sigma_contact=sigma_c))
        solve_figure(result, r["point"] * options.sigma_point,
                     r["distance"] * options.sigma_distance_value, args.plot,
                     contact_residuals_mm=r["contact"] * sigma_c)
    if not args.quiet:
        print(format_parameter_table(result))
        print(_summary(result))
    for w in result.warnings:
        _warn(w)
    wrote = _write_calibrated(model, result, args.model_out,
                              f"Calibrated by symcal from {args.data} (result {args.out}).\n"
                              f"Nominal model: {model.source}. Values in mm and deg.", args.force)
    wrote_plot = f", {args.plot}" if args.plot else ""
    print(f"wrote {args.out}{wrote_plot}" + (f" and {args.model_out}" if wrote else ""))
    if not result.calibrated:
        if args.quiet:  # otherwise the summary above has said it
            _warn(f"verdict: {result.verdict}: {result.verdict_reason}")
        return EXIT_NOT_CONVERGED
    return EXIT_OK


# -- verify ------------------------------------------------------------------------
def format_verification(before: dict, after: dict) -> str:
    rows = [f"{'protocol':<34}{'before':>12}{'after':>12}"]
    for key, label in (("gauge", "gauge moves"), ("configuration", "configuration scatter")):
        for stat in ("mean_mm", "max_mm"):
            rows.append(f"{label + ' ' + stat.split('_')[0] + ' [mm]':<34}"
                        f"{before[key][stat]:>12.4f}{after[key][stat]:>12.4f}")
    rows.append(f"({after['gauge']['n']} gauge moves of 80-440 mm; "
                f"{after['configuration']['n_poses']} poses in every reachable branch)")
    return "\n".join(rows)


def _verify(model, deviations: dict, truth_devs: dict, settings):
    from ..kinematics.chain import Chain
    from ..kinematics.ik import IK
    from ..use.verify import verify_parameters

    ik = IK(Chain(model))
    p_true = model.with_deviations(truth_devs).nominal_vector()
    before = verify_parameters(model, model.nominal_vector(), p_true, settings, ik)
    after = verify_parameters(model, model.with_deviations(deviations).nominal_vector(), p_true,
                              settings, ik)
    return before, after


def cmd_verify(args) -> int:
    from ..kinematics.model import load_model
    from ..fit.result import result_from_json
    from ..use.verify import VerifySettings

    if args.measured:
        from ..use.verify_plan import statistics_from_measured
        stats = statistics_from_measured(args.measured)
        if not {"nominal", "calibrated"} <= set(stats):
            raise InputError(f"{args.measured}: needs the rows of both models (nominal and "
                             "calibrated) as written by --plan-moves")
        before, after = stats["nominal"], stats["calibrated"]
        print(format_verification(before, after))
        _write_verify(args, before, after)
        return EXIT_OK
    model = load_model(args.model)
    if not args.result:
        raise InputError("give --result RESULT.json (or --measured FILE)")
    result = result_from_json(args.result)
    for name in list(result.parameters):
        model.index(name)
    if not result.success:
        _warn(f"{args.result} did not converge (status {result.status}); verifying it anyway")
    settings = VerifySettings(n_moves=args.moves, n_poses=args.n_poses, seed=args.seed)
    if args.plan_moves:
        from ..use.verify_plan import write_plan
        calibrated = model.with_deviations(result.deviations())
        counts = write_plan(args.plan_moves, model, {"nominal": model.nominal_vector(),
                                                      "calibrated": calibrated.nominal_vector()},
                            settings, comments=[f"symcal verify plan for {model.name}, result "
                                                f"{args.result}, seed {args.seed}"])
        print(f"wrote {args.plan_moves}: " + "; ".join(
            f"{k}: {v['moves']} gauge moves, {v['poses']} poses" for k, v in counts.items()))
        return EXIT_OK
    if not args.truth:
        raise InputError("give --truth TRUTH.json (simulation), --plan-moves FILE (a program "
                         "for the real robot) or --measured FILE (its readings)")
    from ..sim.simulate import truth_from_json
    truth = truth_from_json(args.truth)
    for name in list(truth.deviations):
        model.index(name)
    before, after = _verify(model, result.deviations(), truth.deviations, settings)
    print(format_verification(before, after))
    _write_verify(args, before, after)
    return EXIT_OK


def _write_verify(args, before, after):
    from .._io import atomic_write

    if args.json:
        with atomic_write(args.json) as fh:
            json.dump({"before": before, "after": after}, fh, indent=2)
    if args.plot:
        from ..plots import verify_figure
        verify_figure(before, after, args.plot)
    written = [p for p in (args.json, args.plot) if p]
    if written:
        print("wrote " + " and ".join(written))


# -- analyze -----------------------------------------------------------------------
def cmd_analyze(args) -> int:
    from ..analysis.identifiability import AnalysisSettings, analyze_campaign, format_analysis
    from ..measurements.campaign import campaign_from_csv
    from ..kinematics.model import load_model
    from ..fit.result import _clean, result_from_json
    from .._io import atomic_write

    model = load_model(args.model)
    campaign = campaign_from_csv(args.data, n_joints=model.n_joints)
    result = result_from_json(args.result) if args.result else None
    a = analyze_campaign(model, campaign, result,
                         AnalysisSettings(sigma=args.sigma, scaling=args.scaling,
                                          sigma_contact=args.sigma_contact,
                                          sigma_spacing=args.sigma_spacing))
    print(format_analysis(a, {n: model.unit(n) for n in model.identified}))
    from ..measurements.checks import campaign_warnings, likely_unit_mistakes
    for w in likely_unit_mistakes(model, campaign) + campaign_warnings(model, campaign):
        _warn(w)
    if a["rank"] < a["n_parameters"]:
        _warn(f"rank deficient: {a['n_parameters'] - a['rank']} direction(s) cannot be "
              "identified from this campaign (see 'unidentifiable' above)")
    if args.json:
        text = json.dumps(_clean(a), indent=2, allow_nan=False)
        with atomic_write(args.json) as fh:
            fh.write(text + "\n")
    if args.plot:
        from ..plots import analysis_figure
        analysis_figure(a, args.plot)
    written = [p for p in (args.json, args.plot) if p]
    if written:
        print("wrote " + " and ".join(written))
    return EXIT_OK


# -- measure -----------------------------------------------------------------------
def cmd_measure(args) -> int:
    from ..measurements.campaign import campaign_to_csv
    from ..vision.camera import camera_from_file
    from ..vision.detect import DetectSettings
    from ..vision.measure import (campaign_from_measurements, measure_images,
                                 measurements_to_csv, read_poses)

    if not args.diameter > 0:
        raise InputError(f"--diameter must be positive, got {args.diameter}")
    lo, hi = _floats(args.standoff_range.replace(":", ","), "--standoff-range")[:2] \
        if args.standoff_range.count(":") == 1 else (None, None)
    if lo is None or not 0 < lo < hi:
        raise InputError(f"--standoff-range: expected LOW:HIGH in mm, got {args.standoff_range!r}")
    camera = camera_from_file(args.camera)
    poses = read_poses(args.poses) if args.poses else None
    results = measure_images(args.images, camera, args.diameter, DetectSettings(z_range=(lo, hi)))
    failed = [(n, m) for n, m in results if not m.ok]
    for n, m in failed:
        _warn(f"{n}: {m.status}")
    if len(failed) == len(results):
        raise InputError(f"none of the {len(results)} images was measured (first: "
                         f"{failed[0][0]}: {failed[0][1].status}); nothing written")
    if poses is not None:
        given = {Path(n).name for n, _ in results}
        unseen = [k for k in poses if k not in given]
        if unseen:
            _warn(f"{args.poses}: {len(unseen)} image(s) it lists were not given: "
                  + ", ".join(unseen[:5]) + (" ..." if len(unseen) > 5 else ""))
    if poses is None:
        measurements_to_csv(results, args.out)
        what = "measurements"
    else:
        campaign, missing, dropped = campaign_from_measurements(results, poses, source=args.poses)
        for n in missing:
            _warn(f"{n}: no row in {args.poses}")
        for g, why in dropped.items():
            _warn(f"group {g} left out of the campaign: {why}")
        campaign_to_csv(campaign, args.out)
        what = f"a campaign of {campaign.n_rows} rows"
    n_ok = len(results) - len(failed)
    print(f"measured {n_ok} of {len(results)} images; wrote {what} to {args.out}")
    unseen_any = poses is not None and bool(unseen)
    return (EXIT_NOT_CONVERGED if failed or (poses is not None and (missing or dropped))
            or unseen_any else EXIT_OK)


# -- camera calibrate -------------------------------------------------------------
def cmd_camera_calibrate(args) -> int:
    from ..vision.calibrate import board_from_spec, calibrate_camera, write_camera_file

    board = board_from_spec(args.board)
    missing = [p for p in args.images if not Path(p).is_file()]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise InputError(f"{missing[0]}: no such image file{more}")
    if Path(args.out).suffix.lower() not in (".yaml", ".yml", ".json", ".xml"):
        raise InputError(f"--out {args.out}: use .yaml, .json or .xml (OpenCV FileStorage)")
    r = calibrate_camera(args.images, board, k3=args.k3)
    for why in r.failed:
        _warn(why)
    K, d = r.camera.K, r.camera.dist
    print(f"{len(r.per_view_rms_px)} of {len(args.images)} views used; reprojection RMS "
          f"{r.rms_px:.4f} px (worst view {max(r.per_view_rms_px.values()):.4f} px)")
    print(f"fx {K[0, 0]:.3f}  fy {K[1, 1]:.3f}  cx {K[0, 2]:.3f}  cy {K[1, 2]:.3f} px; "
          f"distortion {' '.join(f'{v:+.5g}' for v in d)}")
    if r.rms_px > 1.0:
        _warn(f"reprojection RMS {r.rms_px:.2f} px is high: check the board spec "
              f"({args.board}: inner corners and square size) and the focus")
    write_camera_file(r.camera, args.out, comment=f"symcal camera calibrate, board {args.board}, "
                      f"{len(r.per_view_rms_px)} views, RMS {r.rms_px:.4f} px")
    print(f"wrote {args.out}")
    return EXIT_NOT_CONVERGED if r.failed else EXIT_OK


# -- demo --------------------------------------------------------------------------
def cmd_demo(args) -> int:
    from ..measurements.campaign import campaign_to_csv
    from ..fit.identify import Identification, SolveOptions
    from ..kinematics.model import load_model
    from ..sim.simulate import SimulationSettings, simulate_campaign, truth_to_json
    from ..use.verify import VerifySettings
    from .._io import atomic_write

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder (the demo writes several "
                         "files into a folder)")
    model = load_model("tx60")
    print(f"symcal demo: {model.name}, the paper's setting (4 spheres x 50 poses at stand-offs "
          "150/200 mm, 10 gauge pairs, sigma 0.02 mm)")
    campaign, truth = simulate_campaign(model, None, SimulationSettings(seed=args.seed))
    campaign_to_csv(campaign, out / "campaign.csv")
    truth_to_json(truth, out / "truth.json")
    result = Identification(model, campaign).solve(SolveOptions())
    result.to_json(out / "result.json")
    print()
    print(format_parameter_table(result, truth.deviations))
    print(_summary(result))
    for w in result.warnings:
        _warn(w)
    wrote = _write_calibrated(model, result, out / "tx60-calibrated.toml",
                              "Calibrated by symcal demo.", force=False)
    before, after = _verify(model, result.deviations(), truth.deviations, VerifySettings())
    with atomic_write(out / "verify.json") as fh:
        json.dump({"before": before, "after": after}, fh, indent=2)
    print()
    print(format_verification(before, after))
    print(f"\nfiles in {out}/: campaign.csv truth.json result.json verify.json"
          + (" tx60-calibrated.toml" if wrote else ""))
    return EXIT_OK if result.calibrated else EXIT_NOT_CONVERGED


# -- parser ------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="symcal", description=__doc__.split("\n")[0])
    p.add_argument("--version", action="version", version="symcal 0.1.0")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="draw a synthetic campaign with known truth")
    s.add_argument("--model", required=True, help="model TOML, or a built-in name (tx60)")
    s.add_argument("--out", required=True, help="campaign CSV to write")
    s.add_argument("--truth", required=True, help="truth JSON to write")
    s.add_argument("--deviations", default="paper",
                   help="'paper' (Table 2, default), 'random' (drawn with --seed) or a JSON file")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--spheres", type=int, default=4)
    s.add_argument("--poses-per-sphere", type=int, default=50)
    s.add_argument("--standoffs", default="150,200", help="mm, comma-separated")
    s.add_argument("--sigma", type=float, default=0.02, help="centring noise on x, y [mm]")
    s.add_argument("--sigma-z", type=float, default=0.05, help="noise on z [mm]")
    s.add_argument("--pairs", type=int, default=10, help="distance pairs")
    s.add_argument("--branches", choices=("random", "home"), default="random")
    s.add_argument("--kind", choices=("camera", "contact"), default="camera",
                   help="camera: spheres and gauge pairs (the paper); contact: a ball in pairs "
                        "of sockets, for any chain (--spheres plates, --poses-per-sphere rows "
                        "per socket, --sigma seating noise)")
    s.add_argument("--spacing", type=float, default=50.0, help="socket spacing [mm] (contact)")
    s.add_argument("--from-plan", metavar="PLAN.csv",
                   help="measure the rows of a `symcal plan` CSV instead of drawing poses")
    s.set_defaults(func=cmd_simulate,
                    files=FileRoles(inputs=("model", "deviations", "from_plan"),
                                    outputs=("out", "truth")))

    s = sub.add_parser("solve", help="identify the parameters from a campaign")
    s.add_argument("--model", required=True)
    s.add_argument("--data", required=True, help="campaign CSV")
    s.add_argument("--out", required=True, help="result JSON to write")
    s.add_argument("--bound", action="append", metavar="NAME=LO:HI",
                   help="deviation bound, e.g. a2=-3:3 (repeatable)")
    s.add_argument("--bounds", metavar="FILE", help="TOML file with a [bounds] table")
    s.add_argument("--no-bounds", action="store_true",
                   help="no bounds at all (reproduces the paper's unbounded behaviour)")
    s.add_argument("--sigma", type=float, default=0.02, help="point-row sigma [mm]")
    s.add_argument("--sigma-distance", type=float, default=None,
                   help="distance-residual sigma [mm] (default sqrt(2) * --sigma)")
    s.add_argument("--sigma-contact", type=_sigma_or_auto, default="auto",
                   help="contact-row sigma per coordinate [mm], or 'auto' (the default): "
                        "estimated from the contact residuals (with --prior evidence, in the "
                        "same loop as the prior scales; else at least 0.2 mm)")
    s.add_argument("--max-sigma-contact", type=float, default=3.0,
                   help="with --sigma-contact auto, verdict 'poor fit' above this estimated "
                        "contact sigma [mm] (default 3: the model or the joint data are wrong)")
    s.add_argument("--sigma-spacing", type=float, default=0.01,
                   help="socket-spacing sigma [mm]: the plate's machining tolerance (default "
                        "0.01, an IT7 hole spacing over 50 mm)")
    s.add_argument("--prior", choices=("evidence", "fixed"), default="evidence",
                   help="scales of the model's prior on the deviations: 'evidence' (default) "
                        "chooses one for the lengths and one for the angles from the data "
                        "(empirical Bayes); 'fixed' uses the model file's sds")
    s.add_argument("--no-reject", action="store_true", help="keep every row (no outlier rejection)")
    s.add_argument("--hessian", choices=("gauss-newton", "exact"), default="gauss-newton")
    s.add_argument("--model-out", help="write the calibrated model TOML here (only for the "
                   "verdict 'calibrated', unless --force)")
    s.add_argument("--force", action="store_true",
                   help="write --model-out whatever the verdict (the file then says so)")
    s.add_argument("--max-sigma-factor", type=float, default=3.0,
                   help="verdict 'poor fit' above this posterior sigma factor sqrt(chi2/dof) "
                        "(default 3)")
    s.add_argument("--plot", help="write the deviations (with 2-std bars) and residuals as a PNG")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_solve,
                    files=FileRoles(inputs=("model", "data", "bounds"),
                                    outputs=("out", "model_out"),
                                    plots=("plot",)))

    s = sub.add_parser("verify", help="the paper's verification protocols: in simulation, or "
                                      "planned for and measured on the real robot")
    s.add_argument("--model", default="tx60")
    s.add_argument("--result")
    s.add_argument("--truth", help="truth JSON (simulation)")
    s.add_argument("--plan-moves", metavar="PLAN.csv",
                   help="write the gauge moves and configuration test as joint targets to run")
    s.add_argument("--measured", metavar="PLAN.csv",
                   help="the plan with the readings filled in: compute the figures from them")
    s.add_argument("--moves", type=int, default=50)
    s.add_argument("--n-poses", type=int, default=10)
    s.add_argument("--seed", type=int, default=12345)
    s.add_argument("--json", help="write the figures as JSON here")
    s.add_argument("--plot", help="write before/after errors as a PNG here")
    s.set_defaults(func=cmd_verify,
                    files=FileRoles(inputs=("model", "result", "truth", "measured"),
                                    outputs=("plan_moves", "json"),
                                    plots=("plot",)))

    s = sub.add_parser("analyze", help="identifiability: rank, null space, base parameters, "
                                       "observability, predicted std")
    s.add_argument("--model", required=True)
    s.add_argument("--data", required=True, help="campaign CSV")
    s.add_argument("--result", help="evaluate at this result's parameters (default: nominal)")
    s.add_argument("--sigma", type=float, default=None,
                   help="point sigma [mm] (default 0.02, or the sigma the result's solve used)")
    s.add_argument("--sigma-contact", type=float, default=None,
                   help="contact-row sigma [mm] (default 0.2, or the sigma the result's solve "
                        "used, perhaps estimated)")
    s.add_argument("--sigma-spacing", type=float, default=None,
                   help="socket-spacing sigma [mm] (default 0.01, or the result's)")
    s.add_argument("--scaling", choices=("norm", "range"), default="norm",
                   help="column scaling: unit norm (default) or expected deviation ranges")
    s.add_argument("--json", help="write the figures as JSON here")
    s.add_argument("--plot", help="write the singular values and correlations as a PNG here")
    s.set_defaults(func=cmd_analyze,
                    files=FileRoles(inputs=("model", "data", "result"),
                                    outputs=("json",),
                                    plots=("plot",)))

    s = sub.add_parser("measure", help="sphere centres from images (OpenCV)")
    s.add_argument("--camera", required=True, help="OpenCV calibration file (YAML or JSON)")
    s.add_argument("--diameter", type=float, required=True, help="sphere diameter [mm]")
    s.add_argument("images", nargs="+", metavar="IMAGE")
    s.add_argument("--out", required=True,
                   help="measurement CSV, or with --poses the campaign CSV for symcal solve")
    s.add_argument("--poses", help="CSV image,kind,group,q1..qn,length to join the images to")
    s.add_argument("--standoff-range", default="30:2000", metavar="LOW:HIGH",
                   help="plausible stand-offs [mm]; other apparent sizes are rejected")
    s.set_defaults(func=cmd_measure,
                    files=FileRoles(inputs=("camera", "images", "poses"),
                                    outputs=("out",),
                                    positional=("images",)))

    s = sub.add_parser("camera", help="camera tools: calibrate from chessboard views")
    csub = s.add_subparsers(dest="camera_command", required=True)
    s = csub.add_parser("calibrate", help="intrinsics and distortion from chessboard images "
                                          "(OpenCV), written as OpenCV's FileStorage file")
    s.add_argument("--board", required=True, metavar="chessboard:COLSxROWS:SQUARE_MM",
                   help="inner-corner counts and square size, e.g. chessboard:9x6:25")
    s.add_argument("images", nargs="+", metavar="IMAGE")
    s.add_argument("--out", required=True, help="camera file to write (.yaml or .json)")
    s.add_argument("--k3", action="store_true", help="also estimate the radial term k3")
    s.set_defaults(func=cmd_camera_calibrate,
                    files=FileRoles(inputs=("images",),
                                    outputs=("out",),
                                    positional=("images",)))

    from .real import add_parsers
    add_parsers(sub)
    from .plan import add_parsers as add_plan_parsers
    add_plan_parsers(sub)
    from .use import add_parsers as add_use_parsers
    add_use_parsers(sub)

    s = sub.add_parser("demo", help="simulate, solve and verify the TX60 in the paper's setting")
    s.add_argument("--out", default="symcal-demo", help="output folder (default symcal-demo)")
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=cmd_demo, files=FileRoles(folders=("out",)))

    s = sub.add_parser("example", help="write example inputs for the walk-through: chessboard "
                       "views, sphere images with their poses, targets, spheres",
                       description="Example inputs rendered from a simulated TX60 cell, so that "
                       "every command of README's walk-through runs before a cell exists.",
                       epilog="example: symcal example --out . && symcal camera calibrate "
                       "--board chessboard:9x6:25 board/*.png --out cam.yaml")
    s.add_argument("--out", default=".", help="folder to write into (default: the current one)")
    s.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    s.set_defaults(func=cmd_example, files=FileRoles(folders=("out",)))

    s = sub.add_parser("data", help="where the public example data is (the MUKCa robots)")
    dsub = s.add_subparsers(dest="data_command", required=True, metavar="path")
    d = dsub.add_parser("path", help="print the folder of a data set",
                        description="Print the folder of a public data set: $SYMCAL_MUKCA, "
                        "else ../shared/data/mukca beside the source tree or above the current "
                        "folder.", epilog="example: symcal urdf import \"$(symcal data path "
                        "mukca)/urdf/panda.urdf\" --tip ball_link --out panda.toml")
    d.add_argument("name", choices=("mukca",), help="the data set")
    d.set_defaults(func=cmd_data_path)
    _finish_help(p)
    return p


def cmd_example(args) -> int:
    from ..sim.examples import write_examples

    written = write_examples(args.out, args.seed)
    out = Path(args.out)
    print(f"wrote {len(written)} files in {out}/: board/ (chessboard views), images/ and "
          "poses.csv (sphere images and their joints), targets.csv, spheres.csv, "
          "my_robot.toml, example_camera_true.yaml")
    return EXIT_OK


def data_path(name: str) -> Path:
    """The folder of the public data set `name` (``mukca``), or an InputError saying where
    it was looked for."""
    import os

    env = os.environ.get("SYMCAL_MUKCA")
    looked = []
    if env:
        if (Path(env) / "data").is_dir():
            return Path(env).resolve()
        raise InputError(f"SYMCAL_MUKCA={env}: not the {name} data set (no data/ folder in it)")
    starts = [Path(__file__).resolve().parents[1], Path.cwd().resolve()]
    for start in starts:
        for folder in (start, *start.parents):
            cand = folder / "shared" / "data" / "mukca"
            if (cand / "data").is_dir():
                return cand
        looked.append(f"shared/data/mukca above {start}")
    raise InputError(f"the {name} data set was not found (looked in {'; '.join(looked)}): set "
                     "SYMCAL_MUKCA to its folder")


def cmd_data_path(args) -> int:
    print(data_path(args.name))
    return EXIT_OK


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_files(args, getattr(args, "files", None))
        check_cli_units(args)
        return args.func(args)
    except SymcalError as exc:
        print(f"symcal: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:  # e.g. `symcal analyze ... | head`
        sys.stderr.close()
        return EXIT_OK
    except KeyboardInterrupt:
        print("symcal: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
