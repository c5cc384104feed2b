"""``symcal simulate`` and ``symcal solve``: a campaign with known truth, and the identification."""

from __future__ import annotations

import argparse
from dataclasses import replace

from ..errors import InputError
from ._common import (EXIT_NOT_CONVERGED, EXIT_OK, _floats, _warn, provenance,
                      sigmas_without_rows, typed)
from ._belongs import plan_decides, write_truth
from ._paths import FileRoles
from ._report import _summary, _write_calibrated, format_parameter_table


def _print_and_write_model(args, model, result) -> bool:
    """The parameter table, the summary and the warnings; the calibrated model TOML (only of
    a `calibrated` result). True when the model was written."""
    if not args.quiet:
        print(format_parameter_table(result))
        print(_summary(result))
    for w in result.warnings:
        _warn(w)
    return _write_calibrated(model, result, args.model_out,
                             f"Calibrated by symcal from {args.data} (result {args.out}).\n"
                             f"Nominal model: {model.source}. Values in mm and deg.", args.force)


def _deviations(args, model):
    from ..sim.truth import deviations_from_file, paper_deviations, random_deviations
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
    from ..measurements.campaign_csv import campaign_to_csv
    from ..kinematics.model_toml import load_model
    from ..sim.simulate import SimulationSettings, simulate_campaign

    plan_decides(args)
    model = load_model(args.model)
    if args.kind == "contact":
        return _simulate_contact(args, model)
    if args.kind in ("tracker", "tracker_pose"):
        return _simulate_tracker(args, model)
    if args.from_plan:
        return _simulate_from_plan(args, model)
    from ..kinematics.ik import closed_form_problem
    why = closed_form_problem(model)
    if why:
        raise InputError(f"--model {args.model}: a camera campaign (--kind camera, the default) "
                         f"is simulated for a 6R arm with a spherical wrist ({why}); for this "
                         "arm, simulate --kind contact, tracker or tracker_pose")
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
    write_truth(truth, args.truth, args.out, model)
    n_point = int((campaign.kind == "point").sum())
    print(f"wrote {args.out}: {n_point} point rows on {len(campaign.sphere_groups)} spheres, "
          f"{len(campaign.distance_pairs)} distance pairs; truth in {args.truth}")
    return EXIT_OK


def _simulate_from_plan(args, model) -> int:
    """Measurements for a plan of `symcal plan`, on a true robot."""
    import numpy as np

    from ..measurements.campaign_csv import campaign_from_csv, campaign_to_csv
    from ..sim.simulate import contact_measurements_for_plan, measurements_for_plan

    plan = campaign_from_csv(args.from_plan, model.n_joints)
    if np.any(plan.kind == "contact"):  # a contact plan: the ball seated by the true robot
        if args.deviations == "paper" and (model.n_joints != 6 or "Staubli" not in model.name):
            args.deviations = "random"
        campaign, truth = contact_measurements_for_plan(
            model, plan, _deviations(args, model), args.sigma, np.random.default_rng(args.seed))
    else:
        campaign, truth = measurements_for_plan(model, plan, _deviations(args, model),
                                                args.sigma, args.sigma_z,
                                                np.random.default_rng(args.seed))
    campaign_to_csv(campaign, args.out, comments=[
        f"simulated measurements of the plan {args.from_plan}: {model.name}, sigma "
        f"{args.sigma} mm, sigma_z {args.sigma_z} mm, seed {args.seed}"])
    write_truth(truth, args.truth, args.out, model)
    print(f"wrote {args.out}: the {plan.n_rows} rows of {args.from_plan} measured on the true "
          f"robot; truth in {args.truth}")
    return EXIT_OK


def _simulate_contact(args, model) -> int:
    """Ball-in-socket data of any revolute chain (numerical IK), with known truth."""
    import numpy as np

    from ..measurements.campaign_csv import campaign_to_csv
    from ..sim.truth import Truth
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
    write_truth(Truth(model.name, {k: float(v) for k, v in devs.items()}, sockets,
                      {"kind": "contact", "sigma": args.sigma, "seed": args.seed}), args.truth,
                args.out, model)
    n = int(np.sum(campaign.kind == "contact"))
    print(f"wrote {args.out}: {n} contact rows in {len(campaign.contact_groups)} sockets, "
          f"{len(campaign.spacing_rows)} spacings; truth in {args.truth}")
    return EXIT_OK


def _simulate_tracker(args, model) -> int:
    """An external instrument's rows (stations, a target nest), with known truth."""
    from ..measurements.campaign_csv import campaign_to_csv
    from ..sim.tracker import TrackerSettings, simulate_tracker_campaign

    if args.deviations == "paper" and (model.n_joints != 6 or "Staubli" not in model.name):
        args.deviations = "random"
    settings = TrackerSettings(kind=args.kind, poses=args.poses, stations=args.stations,
                               targets=args.targets, sigma=args.sigma, ppm=args.ppm,
                               sigma_angle=args.sigma_angle, seed=args.seed)
    campaign, truth = simulate_tracker_campaign(model, _deviations(args, model), settings)
    campaign_to_csv(campaign, args.out, comments=[
        f"simulated by symcal: {model.name}, {args.kind} rows, {args.poses} poses x "
        f"{args.stations} station(s) x {args.targets} target(s), noise {args.sigma} mm + "
        f"{args.ppm} ppm, seed {args.seed}"])
    write_truth(truth, args.truth, args.out, model)
    print(f"wrote {args.out}: {campaign.n_rows} {args.kind} rows from {args.stations} "
          f"station(s) on {args.targets} target(s); truth in {args.truth}")
    return EXIT_OK


def _solve_tracker(args, model, campaign) -> int:
    """``symcal solve`` on a campaign with tracker rows (alone, or beside camera and contact
    rows: one identification solves them all)."""
    from ..fit.identify import Identification, SolveOptions

    options = SolveOptions(sigma_point=args.sigma, sigma_distance=args.sigma_distance,
                           bounded=not args.no_bounds, max_sigma_factor=args.max_sigma_factor,
                           reject_outliers=not args.no_reject, hessian=args.hessian,
                           sigma_spacing=args.sigma_spacing, prior=args.prior,
                           errors=args.errors, sigma_tracker=args.tracker_sigma,
                           tracker_ppm=args.tracker_ppm,
                           sigma_tracker_angle=args.tracker_sigma_angle,
                           **_contact_sigma_options(args))
    ignored = [flag for flag, on in (("--plot", args.plot),
                                     ("--nongeometric", args.nongeometric != "model")) if on]
    if ignored:
        _warn(f"{', '.join(ignored)}: not used with tracker rows in this version")
    result = Identification(model, campaign).solve(options)
    result = replace(result, provenance=provenance({"model": args.model, "data": args.data},
                                                   args.argv))
    result.to_json(args.out)
    wrote = _print_and_write_model(args, model, result)
    print(f"wrote {args.out}" + (f" and {args.model_out}" if wrote else ""))
    if not result.calibrated:
        if args.quiet:
            _warn(f"verdict: {result.verdict}: {result.verdict_reason}")
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _solve_model(args):
    from ..kinematics.bounds_toml import bounds_from_specs, bounds_from_toml
    from ..kinematics.model_toml import load_model

    model = load_model(args.model)
    if args.bounds:
        model = bounds_from_toml(args.bounds, model)
    if args.bound:
        model = model.with_bounds(bounds_from_specs(args.bound, model))
    return model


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
    from ..measurements.campaign_csv import campaign_from_csv
    from ..fit.identify import Identification, SolveOptions
    from ..analysis.nongeometric import parse_mode, solve_nongeometric

    model = _solve_model(args)
    campaign = campaign_from_csv(args.data, n_joints=model.n_joints)
    for line in sigmas_without_rows(args, campaign, typed(args)):
        _warn(line + ": it has no effect here")
    if len(campaign.tracker_rows):
        return _solve_tracker(args, model, campaign)
    options = SolveOptions(sigma_point=args.sigma, sigma_distance=args.sigma_distance,
                           bounded=not args.no_bounds, reject_outliers=not args.no_reject,
                           hessian=args.hessian, max_sigma_factor=args.max_sigma_factor,
                           sigma_spacing=args.sigma_spacing, prior=args.prior,
                           errors=args.errors, **_contact_sigma_options(args))
    mode = parse_mode(args.nongeometric)
    problem = None
    if mode == "model":
        problem = Identification(model, campaign)
        result = problem.solve(options)
        if not model.terms and options.errors == "independent":
            from ..analysis.richer import check_richer

            def solve_rich(m, c, o):
                nonlocal problem
                problem = Identification(m, c)
                return problem.solve(o)

            first = problem
            model, result = check_richer(model, campaign, options, result, solve_rich)
            if (result.solver.get("selection") or {}).get("reason", "").startswith(
                    "the identified set"):
                problem = first
    else:
        def solve(m, c, o, x0=None):
            nonlocal problem
            problem = Identification(m, c)
            return problem.solve(o, x0=x0)

        progress = None if args.quiet else (lambda msg: print(f"nongeometric auto: {msg}",
                                                               flush=True))
        model, result = solve_nongeometric(model, campaign, options, mode, progress=progress,
                                           solve=None if mode == "auto" else solve)
        if problem is None and args.plot:  # auto: its candidates ran without a C compile
            problem = Identification(model, campaign, compiled=False)
    result = replace(result, provenance=provenance({"model": args.model, "data": args.data},
                                                   args.argv))
    result.to_json(args.out)
    if args.plot:
        from ..plots import solve_figure
        sigma_c = result.solver["sigma_contact_mm"]  # the sigma used (perhaps estimated)
        r = problem.weighted_residuals(result.x, options=replace(options, sigma_contact=sigma_c))
        lay, shown = problem.layout, replace(options, sigma_contact=sigma_c)
        solve_figure(result, lay.to_mm("point", r["point"], shown),
                     lay.to_mm("distance", r["distance"], shown), args.plot,
                     contact_residuals_mm=r["contact"] * sigma_c)
    wrote = _print_and_write_model(args, model, result)
    wrote_plot = f", {args.plot}" if args.plot else ""
    print(f"wrote {args.out}{wrote_plot}" + (f" and {args.model_out}" if wrote else ""))
    if not result.calibrated:
        if args.quiet:  # otherwise the summary above has said it
            _warn(f"verdict: {result.verdict}: {result.verdict_reason}")
        return EXIT_NOT_CONVERGED
    return EXIT_OK


KIND_CHOICES = ("camera", "contact", "tracker", "tracker_pose")
KIND_HELP = ("camera (default): spheres and gauge pairs (the paper); contact: a ball in pairs "
             "of sockets, "
             "for any chain (--spheres plates, --poses-per-sphere rows per socket, --sigma "
             "seating noise); tracker, tracker_pose: an external instrument (--poses, "
             "--stations, --targets, --sigma + --ppm, --sigma-angle)")


def _tracker_simulate_args(s) -> None:
    """``simulate``'s options of the tracker kinds."""
    s.add_argument("--poses", type=int, default=60, help="robot poses per station (tracker)")
    s.add_argument("--stations", type=int, default=1,
                   help="instrument stations, each with its own frame (tracker)")
    s.add_argument("--targets", type=int, default=1, help="targets on the flange (tracker)")
    s.add_argument("--ppm", type=float, default=5.0,
                   help="instrument noise proportional to distance [um/m] (tracker; default 5)")
    s.add_argument("--sigma-angle", type=float, default=0.01,
                   help="orientation noise [deg] (tracker_pose; default 0.01)")


def _tracker_solve_args(s) -> None:
    """``solve``'s sigmas of the tracker kinds."""
    s.add_argument("--tracker-sigma", type=float, default=0.02,
                   help="tracker rows: the instrument's constant sigma a per coordinate [mm] "
                        "of a + b * distance (default 0.02)")
    s.add_argument("--tracker-ppm", type=float, default=5.0,
                   help="tracker rows: b of a + b * distance [um/m] (default 5)")
    s.add_argument("--tracker-sigma-angle", type=float, default=0.01,
                   help="tracker_pose rows: orientation sigma [deg] (default 0.01)")


def add_parsers(sub) -> None:
    """The ``simulate`` and ``solve`` subcommands."""
    s = sub.add_parser("simulate", help="draw a synthetic campaign with known truth")
    s.add_argument("--model", required=True, help="model TOML, or a built-in name (tx60)")
    s.add_argument("--out", required=True, help="campaign CSV to write")
    s.add_argument("--truth", required=True, help="truth JSON to write")
    s.add_argument("--deviations", default="paper",
                   help="'paper' (Table 2, default), 'random' (drawn with --seed) or a JSON file")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--spheres", type=int)
    s.add_argument("--poses-per-sphere", type=int)
    s.add_argument("--standoffs", help="mm, comma-separated (default 150,200)")
    s.add_argument("--sigma", type=float, default=0.02, help="centring noise on x, y [mm]")
    s.add_argument("--sigma-z", type=float, default=0.05, help="noise on z [mm]")
    s.add_argument("--pairs", type=int, help="distance pairs (default 10)")
    s.add_argument("--branches", choices=("random", "home"))
    s.add_argument("--kind", choices=KIND_CHOICES, help=KIND_HELP)
    _tracker_simulate_args(s)
    s.add_argument("--spacing", type=float, help="socket spacing [mm] (contact, default 50)")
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
                   help="bound on a deviation from the nominal [mm for lengths, deg for "
                        "angles], e.g. a2=-3:3 (repeatable); a bound the data push against is "
                        "named in the verdict (default: the model's [bounds], 5 mm and 2 deg unless it says)")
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
    s.add_argument("--errors", choices=("independent", "correlated"), default="independent",
                   help="contact rows' error model: 'independent' (default) or 'correlated' "
                        "within a socket over the joint angles (white noise plus a Gaussian "
                        "process, sizes by the evidence; generalised least squares, and its "
                        "std count the correlation)")
    s.add_argument("--nongeometric", default="model", metavar="MODE",
                   help="joint-error terms a sin(k q) + b cos(k q) on every joint: 'model' "
                        "(default: what the model file's [nongeometric] table declares, "
                        "geometric without one), 'none' (geometric), 'h1'..'h4' (harmonics up "
                        "to that order), 'compliance' (joint deflection under the links' "
                        "gravity, from the model's masses), 'compliance+h1'..'compliance+h4' "
                        "(both), 'auto' (the candidate of the largest evidence)")
    _tracker_solve_args(s)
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
