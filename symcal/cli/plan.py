"""``symcal plan``: optimal measurement poses (see :mod:`symcal.planning`)."""

from __future__ import annotations

import json

from ._belongs import plan_record
from ._paths import FileRoles
from ._common import EXIT_OK, _floats, _warn
from ..errors import InputError
from ._plan_inputs import plan_spheres as _plan_spheres, task_poses as _task_poses


def _progress(enabled: bool):
    if not enabled:
        return None
    import sys
    return lambda msg: print(f"symcal plan: {msg}", file=sys.stderr, flush=True)


def cmd_plan(args) -> int:
    from ..kinematics.model_toml import load_model
    from ..planning.candidates import CandidateSettings
    from ..planning.plan import PlanSettings, plan_campaign

    model = load_model(args.model)
    if args.choose_from:
        return _cmd_choose(args, model)
    if args.kind == "contact":
        return _cmd_contact(args, model)
    if args.sockets or args.spacings:
        raise InputError("--sockets and --spacings plan a contact campaign: add --kind contact")
    if args.rows is not None:
        raise InputError("--rows is the size of a subset of recorded rows: give --choose-from "
                         "CAMPAIGN.csv (or --n-poses for a planned camera campaign)")
    args.criterion = args.criterion or "ds"
    deviations = None
    if args.calibrated or args.result:
        from ._common import _calibrated
        cal, _, _ = _calibrated(args, model)
        # the calibration as deviations from the nominal model, whose closed-form IK is used
        deviations = {n: cal.value(n) - model.value(n) for n in model.parameter_names
                      if cal.value(n) != model.value(n)}
    spheres, augment = _plan_spheres(args, model)
    q_task = None
    if args.task_poses:
        q_task = _task_poses(args.task_poses, model)
    cs = CandidateSettings(views_per_sphere=120 if args.candidates is None else args.candidates,
                           standoffs=_floats(args.standoffs, "--standoffs"),
                           max_tilt=40.0 if args.max_tilt is None else args.max_tilt,
                           z_min=args.z_min, min_wrist=args.min_wrist,
                           pair_views=args.pair_candidates,
                           gauges=_floats(args.gauges, "--gauges"), seed=args.seed,
                           limit_margin=args.margin if args.poses_out else 0.0)
    st = PlanSettings(n_poses=args.n_poses, n_pairs=args.pairs, criterion=args.criterion,
                      min_per_sphere=args.min_per_sphere, n_spheres=args.n_spheres,
                      sigma_point=args.sigma, random_draws=args.random_draws, seed=args.seed)
    plan = plan_campaign(model, spheres, st, cs, augment=augment, q_task=q_task,
                         progress=_progress(not args.quiet), deviations=deviations)
    r = plan.report
    for w in r["warnings"]:
        _warn(w)
    comments = [f"symcal plan for {model.name}: {r['poses']} poses, {r['pairs']} pairs, "
                f"criterion {r['criterion']}, seed {args.seed}",
                "x, y, z = 0, 0, stand-off: what a perfectly centred camera measures; "
                "replace them with the measurements",
                "spheres [mm]: " + _centres(r["spheres"])]

    def figure(path):
        from ..plots import plan_figure
        plan_figure(plan, path)

    _write_outputs(args, plan.campaign, comments, r, figure, plan_record(model, "camera"))
    if args.poses_out:
        from ..planning.poses import pose_files_for_plan
        print(pose_files_for_plan(plan.model, plan.campaign, args.camera, args.diameter,
                                  args.approach, args.margin, args.poses_out, {"plan": args.out}))
    print(_summary(r, args))
    extra = [p for p in (args.report, args.plot) if p]
    if extra:
        print("wrote " + " and ".join(extra))
    return EXIT_OK


def _centres(centres: dict) -> str:
    return "; ".join(f"{k} {', '.join(f'{c:g}' for c in v)}" for k, v in centres.items())


def _write_outputs(args, campaign, comments, report, figure, made_for) -> None:
    """The plan CSV, then the JSON report (with `made_for`, the model and campaign kind the
    plan is for) and the figure when asked for (each atomic)."""
    from .._io import atomic_write
    from ..measurements.campaign_csv import campaign_to_csv

    campaign_to_csv(campaign, args.out, comments=comments)
    if args.report:
        with atomic_write(args.report) as fh:
            json.dump({**report, "made_for": made_for}, fh, indent=1, default=_json_default)
            fh.write("\n")
    if args.plot:
        figure(args.plot)


def _cmd_contact(args, model) -> int:
    """``--kind contact``: which configurations to record in each socket."""
    from ..planning.candidates import spheres_from_csv
    from ..planning.contact import ContactSettings, parse_axis, parse_spacings, plan_contact

    clash = [f for f, v in (("--augment", args.augment), ("--spheres", args.spheres),
                            ("--sphere-candidates", args.sphere_candidates),
                            ("--sphere-grid", args.sphere_grid), ("--calibrated", args.calibrated),
                            ("--result", args.result), ("--task-poses", args.task_poses))
             if v]
    if clash:
        raise InputError(f"--kind contact plans from --sockets; drop {', '.join(clash)}")
    if not args.sockets:
        raise InputError("--kind contact needs --sockets SOCKETS.csv (name,x,y,z in mm)")
    if args.rows is None:
        raise InputError("--kind contact needs --rows N: how many contact rows to plan")
    sockets = spheres_from_csv(args.sockets, "socket")
    spacings = parse_spacings(args.spacings, sockets)
    st = ContactSettings(candidates=500 if args.candidates is None else args.candidates,
                         max_tilt=30.0 if args.max_tilt is None else args.max_tilt,
                         socket_axis=parse_axis(args.socket_axis), margin=args.margin,
                         min_per_socket=args.min_per_sphere, criterion=args.criterion or "ds",
                         random_draws=min(args.random_draws, 20), seed=args.seed)
    plan = plan_contact(model, sockets, spacings, args.rows, st, progress=_progress(not args.quiet))
    r = plan.report
    comments = [f"symcal plan --kind contact for {model.name}: {r['rows']} contact rows on "
                f"{len(sockets)} sockets, criterion {r['criterion']}, seed {args.seed}",
                "x, y, z = 0, 0, 0: the ball at the tool point; record the joint angles with "
                "the ball seated in the socket",
                "sockets [mm]: " + _centres(r["sockets"])]

    def figure(path):
        from ..plots import contact_plan_figure
        contact_plan_figure(plan, model, path)

    _write_outputs(args, plan.campaign, comments, r, figure, plan_record(model, "contact"))
    print(_contact_summary(r, args))
    return EXIT_OK


def _contact_summary(r, args) -> str:
    p = r["plan"]
    lines = [f"wrote {args.out}: {r['rows']} contact rows on {len(r['sockets'])} sockets ("
             + ", ".join(f"{k} {v}" for k, v in r["rows_per_socket"].items())
             + f"), {len(r['spacings'])} spacing{'s' if len(r['spacings']) != 1 else ''}",
             f"  candidates: {r['candidates']['configurations']} configurations "
             f"(numerical IK, self-motion sampled)"]
    if r["efficiency"] is not None:
        lines.append(f"  D_s {r['value']:.3f} (relaxed {r['relaxed_value']:.3f}, certified bound "
                     f"{r['bound']:.3f}): D-efficiency {r['efficiency']:.3f}")
    else:
        lines.append(f"  criterion {r['criterion']}: {r['value']:.6g} (bound {r['bound']:.6g})")
    lines.append(f"  worst std: {p['worst_length_std_mm'] * 1e3:.1f} µm, "
                 f"{p['worst_angle_std_deg'] * 1e3:.2f} mdeg")
    rd, r2 = r.get("random_same_rows"), r.get("random_twice_the_rows")
    if rd:
        text = f"  random {r['rows']} rows (median of {rd['draws']}): {rd['median']:.3f}"
        if r2:
            text += f"; random {2 * r['rows']} rows: {r2['median']:.3f}"
        lines.append(text)
        eq = r.get("equivalent_random_rows")
        lines.append(f"  a random campaign from the same candidates needs about {eq} rows to "
                     f"match ({eq / r['rows']:.1f}x)" if eq else
                     "  no random campaign of the candidates matches it")
    lines.append(f"  joint motion along the plan: {r['joint_motion_deg']:.0f} deg")
    if args.report:
        lines.append(f"  report: {args.report}")
    return "\n".join(lines)


def _cmd_choose(args, model) -> int:
    """``--choose-from``: which K recorded rows would have been enough."""
    from ..measurements.campaign_csv import campaign_from_csv
    from ..planning.choose import candidate_kind, choose_rows, min_rows

    clash = [f for f, v in (("--augment", args.augment), ("--spheres", args.spheres),
                            ("--sphere-candidates", args.sphere_candidates),
                            ("--sphere-grid", args.sphere_grid), ("--calibrated", args.calibrated),
                            ("--result", args.result)) if v]
    if clash:
        raise InputError(f"--choose-from takes the recorded rows as they are; drop {', '.join(clash)}")
    if args.rows is None:
        raise InputError("--choose-from needs --rows K: how many rows to keep")
    campaign = campaign_from_csv(args.choose_from, model.n_joints)
    need = min_rows(candidate_kind(campaign))
    if args.rows < need:
        raise InputError(f"--rows {args.rows}: a kept socket (sphere) needs at least {need} rows")
    choice = choose_rows(model, campaign, args.rows, args.criterion or "task",
                         random_draws=args.random_draws if args.random_draws else 0,
                         seed=args.seed, progress=_progress(not args.quiet))
    r = choice.report
    sub = choice.campaign
    comments = [f"symcal plan --choose-from {args.choose_from}: {r['rows']} of {r['candidates']} "
                f"{r['kind']} rows, criterion {r['criterion']}, model {model.name}",
                "each row's line in " + str(args.choose_from) + ", in order: "
                + ",".join(str(x) for x in r["source_lines"])]

    def figure(path):
        from ..plots import choose_figure
        choose_figure(r, path)

    _write_outputs(args, sub, comments, r, figure,
                   plan_record(model, {"point": "camera"}.get(r["kind"], r["kind"])))
    print(_choose_summary(r, args))
    return EXIT_OK


def _choose_summary(r, args) -> str:
    groups = {"contact": "sockets", "tracker": "stations"}.get(r["kind"], "spheres")
    kept = (f"{r['spacings_kept']} spacing{'s' if r['spacings_kept'] != 1 else ''} kept"
            if r["kind"] == "contact" else "targets' offsets shared" if r["kind"] == "tracker"
            else f"{r['distance_pairs_kept']} distance pairs kept")
    lines = [f"wrote {args.out}: {r['rows']} of {r['candidates']} {r['kind']} rows "
             f"({r['groups_kept']} of {r['groups']} {groups}: "
             + ", ".join(f"{g} {n}" for g, n in r["rows_per_group"].items()) + f"; {kept})"]
    crit = r["criterion"]
    eff = f", efficiency {r['efficiency']:.3f}" if r.get("efficiency") is not None else ""
    if crit == "task":
        lines.append(f"  predicted error of a recorded row from the parameters: "
                     f"{r['predicted_rms_mm'] * 1e3:.0f} µm RMS (all {r['candidates']} rows: "
                     f"{r['all_rows_predicted_rms_mm'] * 1e3:.0f} µm; relaxed bound "
                     f"{r['bound_rms_mm'] * 1e3:.0f} µm{eff})")
    else:
        lines.append(f"  criterion {crit}: {r['value']:.6g} (all rows {r['all_rows_value']:.6g}; "
                     f"relaxed bound {r['bound']:.6g}{eff})")
    rd = r.get("random")
    if rd:
        if crit == "task":
            lines.append(f"  random {r['rows']}-row subsets (median of {rd['draws']}): "
                         f"{rd['median_rms_mm'] * 1e3:.0f} µm")
        else:
            lines.append(f"  random {r['rows']}-row subsets (median of {rd['draws']}): "
                         f"{rd['median']:.6g}")
        eq = r.get("equivalent_random_rows")
        lines.append(f"  a random subset needs about {eq} rows to match ({eq / r['rows']:.1f}x)"
                     if eq else f"  no random subset of the {r['candidates']} rows matches it")
    if args.report:
        lines.append(f"  report: {args.report}")
    return "\n".join(lines)


def _json_default(o):
    import numpy as np
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def _summary(r, args) -> str:
    p, rd = r["plan"], r["random_same_candidates"]
    lines = [f"wrote {args.out}: {r['poses']} poses on {len(r['rows_per_sphere'])} spheres "
             f"({', '.join(f'{k} {v}' for k, v in r['rows_per_sphere'].items())}), "
             f"{r['pairs']} pairs; stand-offs "
             f"{', '.join(f'{k} mm: {v}' for k, v in r['rows_per_standoff_mm'].items())}",
             f"  candidates: {r['candidates']['points']} views, {r['candidates']['pairs']} pairs"]
    if r["criterion"] == "ds" and r["efficiency"] is not None:
        lines.append(f"  D_s {r['value']:.3f} (relaxed {r['relaxed_value']:.3f}, certified bound "
                     f"{r['bound']:.3f}): D-efficiency {r['efficiency']:.3f}")
    else:
        lines.append(f"  criterion {r['criterion']}: {r['value']:.6g} (bound {r['bound']:.6g})")
    text = (f"  worst std: {p['worst_length_std_mm'] * 1e3:.1f} µm, "
            f"{p['worst_angle_std_deg'] * 1e3:.2f} mdeg")
    if rd:
        text += (f"; random {r['poses']} poses (median of {rd['draws']}): "
                 f"{rd['worst_length_std_mm'] * 1e3:.1f} µm, "
                 f"{rd['worst_angle_std_deg'] * 1e3:.2f} mdeg, D_s {rd['ds']:.3f}")
    lines.append(text)
    eq = r["random_equivalent_poses"]
    if eq:
        lines.append(f"  a random campaign from the same candidates needs about {eq} poses "
                     f"to match ({100 * (1 - r['poses'] / eq):.0f}% fewer with the plan)")
    if r.get("before_augment"):
        b = r["before_augment"]
        lines.append(f"  augmenting: D_s {b['ds']:.3f} -> {p['ds']:.3f}; worst length std "
                     f"{b['worst_length_std_mm'] * 1e3:.1f} -> {p['worst_length_std_mm'] * 1e3:.1f} µm")
    lines.append("  O1..O5: " + ", ".join(f"{v:.3g}" for v in p["observability"].values()))
    if args.report:
        lines.append(f"  report: {args.report}")
    return "\n".join(lines)


def add_parsers(sub) -> None:
    s = sub.add_parser("plan", help="optimal measurement poses (D-optimal with the sphere "
                                    "centres as nuisance; cvxpy relaxation, exchange)")
    s.add_argument("--model", required=True)
    s.add_argument("--calibrated", help="take the Jacobian at this calibrated model TOML")
    s.add_argument("--result", help="or at the parameters of this result JSON")
    s.add_argument("--spheres", help="CSV name,x,y,z [mm] of the sphere centres")
    s.add_argument("--sphere-candidates", help="CSV of candidate sphere positions (with --n-spheres)")
    s.add_argument("--sphere-grid", metavar="XMIN,XMAX,YMIN,YMAX,Z,STEP",
                   help="candidate sphere positions on a table grid [mm]: x from XMIN to XMAX and y from "
                   "YMIN to YMAX every STEP, at height Z (with --n-spheres; default: no grid)")
    s.add_argument("--n-spheres", type=int, help="how many of the candidate spheres to use "
                   "(no default: needed with --sphere-candidates and --sphere-grid)")
    s.add_argument("--n-poses", type=int, default=60, help="point rows to plan (default 60)")
    s.add_argument("--pairs", type=int, default=10, help="distance pairs (default 10)")
    s.add_argument("--standoffs", default="150,200", help="mm, comma-separated")
    s.add_argument("--max-tilt", type=float,
                   help="deg: the optical axis from the downward vertical (camera, default 40), "
                        "the tool axis from the socket axis (contact, default 30)")
    s.add_argument("--criterion", choices=("ds", "a", "task", "e"),
                   help="ds: D-optimal on the robot parameters, the sphere centres as "
                        "nuisance (log det of the Schur complement; the default); a: the trace "
                        "of the parameters' covariance (A-optimal); task: the mean predicted "
                        "tool error over --task-poses (the default with --choose-from: over the "
                        "recorded rows); e: the smallest eigenvalue (E-optimal, the weakest "
                        "direction)")
    s.add_argument("--candidates", type=int,
                   help="camera orientations per sphere and stand-off (each in every usable "
                        "IK branch; default 120); contact: configurations per socket (500)")
    s.add_argument("--pair-candidates", type=int, default=200, help="pair starts (default 200)")
    s.add_argument("--gauges", default="100,200,300,400", help="gauge lengths [mm]")
    s.add_argument("--z-min", type=float, help="table plane [mm]: flange and camera stay above "
                                               "(default: the lowest sphere centre)")
    s.add_argument("--min-wrist", type=float, default=10.0,
                   help="smallest |q5| [deg] (wrist singularity; default 10, 0 for none)")
    s.add_argument("--min-per-sphere", type=int, default=5)
    s.add_argument("--sigma", type=float, default=0.02, help="centring noise [mm]")
    s.add_argument("--task-poses", help="CSV with q1..qn [deg]: task poses of --criterion task")
    s.add_argument("--augment", help="existing campaign CSV: plan the poses to add to it")
    s.add_argument("--choose-from", metavar="CAMPAIGN.csv",
                   help="recorded campaign: keep --rows K of its contact (or point) rows, "
                        "chosen by the criterion, with the spacings (distance pairs) they need")
    s.add_argument("--rows", type=int, help="rows to keep with --choose-from, or contact rows "
                   "to plan with --kind contact (no default: required there)")
    s.add_argument("--random-draws", type=int, default=100,
                   help="random campaigns in the comparison (default 100; 0 skips it)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--quiet", action="store_true", help="no stage messages on stderr")
    s.add_argument("--kind", choices=("camera", "contact"), default="camera",
                   help="camera (point + distance rows, default) or contact (a ball in sockets)")
    s.add_argument("--sockets", help="with --kind contact: CSV name,x,y,z [mm] of the socket "
                                     "centres")
    s.add_argument("--spacings", metavar="A~B:L,...",
                   help="with --kind contact: known socket distances [mm]")
    s.add_argument("--socket-axis", default="0,0,1",
                   help="with --kind contact: the sockets' axis as a direction x,y,z in the "
                        "base frame (any length, e.g. 0,0,1 for vertical sockets, the default)")
    s.add_argument("--margin", type=float, default=5.0,
                   help="degrees inside every joint limit (default 5): contact targets, and the "
                        "check of --poses-out")
    s.add_argument("--poses-out", help="pose file a robot can run (CSV, and its .json): approach "
                                       "poses, limit check, expected image (--camera, --diameter)")
    s.add_argument("--camera", help="camera file, for --poses-out")
    s.add_argument("--diameter", type=float, help="sphere diameter [mm], for --poses-out")
    s.add_argument("--approach", type=float, default=100.0,
                   help="mm the approach poses back off along the optical axis (default 100)")
    s.add_argument("--out", required=True, help="plan CSV (campaign format)")
    s.add_argument("--report", help="JSON report")
    s.add_argument("--plot", help="PNG: predicted std against random, weights, 3D poses")
    s.set_defaults(func=cmd_plan, force=False, forceable=False,
                    files=FileRoles(inputs=("model", "calibrated", "result", "spheres", "sphere_candidates", "task_poses", "augment", "choose_from", "sockets", "camera"),
                                    outputs=("out", "report", "poses_out"),
                                    plots=("plot",)))  # a plan is never made at a forced result
