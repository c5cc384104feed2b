"""``symcal urdf``, ``symcal import``, ``symcal split`` and ``symcal evaluate``: real robots."""

from __future__ import annotations

import json
from pathlib import Path

from ._paths import FileRoles
from ._common import EXIT_OK, _warn
from ._evaluate import cmd_evaluate
from ..errors import InputError


def _urdf(args, dest: str = "urdf"):
    """The URDF argument `dest` with its ``--xacro-arg`` and ``--package-path``."""
    from ..robots.urdf import urdf_source

    return urdf_source(getattr(args, dest), args.xacro_arg, args.package_path)


def add_urdf_source_options(s) -> None:
    """``--xacro-arg`` and ``--package-path``: what a xacro file needs to be expanded."""
    s.add_argument("--xacro-arg", action="append", default=[], metavar="NAME:=VALUE",
                   help="an argument of a xacro file (repeat for several)")
    s.add_argument("--package-path", action="append", default=[], metavar="[NAME=]DIR",
                   help="where a xacro's $(find pkg) and package://pkg are: DIR holds the "
                   "packages, or NAME=DIR is the package NAME (repeat; also ROS_PACKAGE_PATH)")


def cmd_urdf_import(args) -> int:
    import numpy as np

    from ..kinematics.chain import Chain
    from ..kinematics.model_toml import model_to_toml
    from ..robots.urdf import model_from_urdf
    from ..analysis.selection import select_identified

    if Path(args.out).resolve() == Path(args.urdf).resolve():
        raise InputError(f"--out {args.out} is the input URDF")
    model, ch = model_from_urdf(_urdf(args), args.tip, args.base, tool=args.tool, name=args.name)
    if not args.all:
        try:
            model, b = select_identified(model)
        except InputError as exc:  # no synthetic campaign to choose the set on
            raise InputError(f"{args.urdf}: {exc}: the identified set is chosen on a "
                             "simulated ball-in-socket campaign, and this chain cannot reach "
                             "one point in enough configurations (too few joints, or parallel "
                             "axes?); --all marks every candidate parameter instead") from None
        red = ", ".join(sorted(b["redundant"]))
        weak = _weak_text(b["weak"])
        faint = _faint_text(b.get("faint") or {})
    rng = np.random.default_rng(0)
    q = rng.uniform(model.limits[:, 0], model.limits[:, 1], (args.check, model.n_joints))
    T_model = Chain(model).tool_pose(q)
    T_urdf = ch.fk(q)  # the URDF's own origins and axes, not the MDH conversion
    err = float(np.max(np.linalg.norm(T_model[:, :3, 3] - T_urdf[:, :3, 3], axis=1)))
    rot = float(np.max(np.abs(T_model[:, :3, :3] - T_urdf[:, :3, :3]))) if args.tool == "frame" \
        else None
    xacro = "".join(f" --xacro-arg {n}:={v}" for n, v in _urdf(args).xacro_args)
    header = (f"Imported by symcal from {args.urdf}{xacro} ({ch.base} -> {ch.tip}, tool "
              f"{args.tool}).\n"
              f"Joints: {', '.join(ch.joints)}"
              + "".join(f" ({j} prismatic, mm)" for j, p in zip(ch.joints, ch.prismatic) if p)
              + ".\n"
              f"Largest FK difference against the URDF over {args.check} random configurations: "
              f"{err:.3g} mm.")
    if not args.all:
        header += f"\nNot identified (redundant for contact data with free sockets): {red}."
        if weak:
            header += f"\nWeak (identified; the prior holds them): {weak}."
        if faint:
            header += f"\nFaint (not identified): {faint}."
    model_to_toml(model, args.out, header=header)
    slides = [j for j, p in zip(ch.joints, ch.prismatic) if p]
    kinds = (f"{len(ch.joints)} joints ({len(slides)} prismatic, values in mm: "
             f"{', '.join(slides)})" if slides else f"{len(ch.joints)} revolute joints")
    print(f"{kinds} ({', '.join(ch.joints)}), tool {args.tool}; "
          f"{len(model.identified)} parameters identified")
    if not args.all:
        print(f"not identified (redundant for contact data with free socket centres): {red}")
        if weak:
            print(f"weak, identified with the prior holding them: {weak}")
        if faint:
            print(f"faint, not identified: {faint}")
    print(f"largest FK difference, URDF against model, over {args.check} random configurations: "
          f"{err:.3g} mm" + (f", rotation {rot:.3g}" if rot is not None else ""))
    if model.masses:
        print(f"masses for --nongeometric compliance: {len(model.masses)} <inertial> elements, "
              f"{sum(m[1] for m in model.masses):.3g} kg on the moving links")
    print(f"wrote {args.out}")
    return EXIT_OK


def cmd_urdf_expand(args) -> int:
    from .._io import atomic_write
    from ..robots.urdf import expanded_urdf

    text = expanded_urdf(_urdf(args))
    with atomic_write(args.out, "wb") as fh:
        fh.write(text)
    print(f"wrote {args.out}: {args.urdf} as a plain URDF (the lines the import's messages "
          "name)")
    return EXIT_OK


def _weak_text(weak: dict) -> str:
    """One line: the weak parameters, what each is confused with at the nominal, and why."""
    if not weak:
        return ""
    parts = [f"{k} (~ {' '.join(sorted(v)) or 'no effect'})" for k, v in sorted(weak.items())]
    return (", ".join(parts) + ": redundant at the nominal's exact geometry (axes exactly "
            "intersecting or perpendicular, a tool on an axis), identifiable on a real arm "
            "only through its deviations")


def _faint_text(faint: dict) -> str:
    if not faint:
        return ""
    return (", ".join(sorted(faint)) + ": redundant at the nominal's exact geometry; a real "
            "arm's deviations separate them too faintly for contact data like these to "
            "determine them (below the fit's rank tolerance)")


def cmd_urdf_export(args) -> int:
    import numpy as np

    from ..kinematics.chain import Chain
    from ..use.compensate import check_compatible
    from ..kinematics.model_toml import load_model
    from ..robots.urdf import chain_from_urdf, model_from_urdf
    from ..robots.urdf_export import export_urdf, joint_errors_path, write_joint_errors
    from ._belongs import check_urdf_of

    side = joint_errors_path(args.out)
    for role, p in (("--urdf", args.urdf), ("--model", args.model)):
        for what, path in (("--out", args.out), (f"the joint-error file {side}", side)):
            if Path(path).resolve() == Path(p).resolve():
                raise InputError(f"{what} is the same file as {role} ({p})")
    full = load_model(args.model)
    calibrated = full.geometric()
    _chain_ends(args, full)
    urdf = _urdf(args)
    nominal, ch = model_from_urdf(urdf, args.tip, args.base, tool=args.tool)
    if calibrated.n_joints != nominal.n_joints:
        raise InputError(f"{args.model}: {calibrated.n_joints} joints, but the chain "
                         f"{ch.base} -> {ch.tip} of {args.urdf} has {nominal.n_joints}")
    check_compatible(nominal, full, f"{args.model} (against {args.urdf}, --tool {args.tool})")
    check_urdf_of(calibrated, nominal, args.model, args.urdf)
    info = export_urdf(nominal, calibrated, urdf, args.out, args.tip, args.base, args.tool)
    rng = np.random.default_rng(0)
    q = rng.uniform(calibrated.limits[:, 0], calibrated.limits[:, 1], (200, calibrated.n_joints))
    exported = chain_from_urdf(args.out, args.tip, args.base)
    err = float(np.max(np.linalg.norm(Chain(calibrated).tool_pose(q)[:, :3, 3]
                                      - exported.fk(q)[:, :3, 3], axis=1)))
    print(f"wrote {args.out}: origins of {', '.join(info['joints'])} and {info['tip_joint']} "
          "changed; every other element kept")
    if full.terms:
        write_joint_errors(full, side, info)
        print(f"wrote {side}: the {len(full.terms)} joint-error terms a URDF cannot hold, with "
              "the formula to apply them (the URDF alone is the geometric part)")
    elif side.exists():
        _warn(f"{side} is from an earlier export: this model has no joint-error terms, so it "
              f"does not belong to {args.out}")
    part = f"the geometric part of {args.model}" if full.terms else args.model
    print(f"largest FK difference, exported URDF against {part}, over 200 random "
          f"configurations: {err:.3g} mm")
    if full.terms:  # what the URDF alone gives up: the terms
        d = np.linalg.norm(Chain(full).tool_pose(q)[:, :3, 3] - exported.fk(q)[:, :3, 3], axis=1)
        print(f"against {args.model} with its {len(full.terms)} joint-error terms: "
              f"{float(np.sqrt(np.mean(d ** 2))):.3g} mm RMS, {float(np.max(d)):.3g} mm largest "
              "(what the URDF alone, without the terms, gives up)")
    return EXIT_OK


def _chain_ends(args, model) -> None:
    """--tip, --base, --tool when not given: from the model's name ``NAME (BASE -> TIP)``."""
    import re

    ends = re.search(r"\(([^()]+?) -> ([^()]+?)\)", model.name)
    if args.tip is None:
        args.tip = ends.group(2) if ends else "ball_link"
    if args.base is None and ends:
        args.base = ends.group(1)
    if args.tool is None:
        args.tool = model.tool_kind


def cmd_import_mukca(args) -> int:
    from ..measurements.campaign_csv import campaign_to_csv
    from ..measurements.importers.mukca import campaign_from_mukca

    c, comments = campaign_from_mukca(args.folder, args.spacing)
    campaign_to_csv(c, args.out, comments=comments)
    n = int((c.kind == "contact").sum())
    print(f"wrote {args.out}: {n} contact rows in {len(c.contact_groups)} sockets, "
          f"{len(c.spacing_rows)} spacings of {args.spacing} mm, {c.n_joints} joints")
    return EXIT_OK


def cmd_import_motive(args) -> int:
    from ..measurements.campaign_csv import campaign_to_csv
    from ..measurements.importers.motive import campaign_from_motive

    if len(args.take) != len(args.poses):
        raise InputError(f"give one --poses joint log per --take ({len(args.take)} takes, "
                         f"{len(args.poses)} joint logs)")
    stations = args.station or None
    if stations and len(stations) != len(args.take):
        raise InputError("give one --station name per --take, or none (S1, S2, ...)")
    bad = next((s for s in stations or [] if not s.strip() or "/" in s or "," in s), None)
    if bad is not None:
        raise InputError(f"--station {bad!r}: a station name is not empty and holds no '/' or "
                         "',' (a row's group is STATION/TARGET)")
    c, comments = campaign_from_motive(args.take, args.poses, stations, args.units,
                                       args.min_frames, args.position_only)
    campaign_to_csv(c, args.out, comments=comments)
    print(f"wrote {args.out}: {c.n_rows} rows ({int((c.kind == 'tracker_pose').sum())} "
          f"tracker_pose, {int((c.kind == 'tracker').sum())} tracker) from "
          f"{len(c.stations)} station(s), targets {', '.join(c.targets)}")
    return EXIT_OK


def cmd_split(args) -> int:
    from ..measurements.campaign_csv import campaign_from_csv, campaign_to_csv
    from ..use.evaluate import split_campaign

    if args.train is not None and (args.fit_on or args.leave_out):
        raise InputError(f"--train splits every socket at random; it cannot be combined with "
                         f"--{'fit-on' if args.fit_on else 'leave-out'} (a split by position)")
    train_fraction = 0.7 if args.train is None else args.train
    c = campaign_from_csv(args.data)
    train, test = split_campaign(c, train_fraction, args.seed, args.leave_out, args.fit_on)
    how = (f"position {args.leave_out} held out" if args.leave_out else
           f"fit on position {args.fit_on}" if args.fit_on else
           f"{train_fraction:g} of every group for training, seed {args.seed}")
    campaign_to_csv(train, args.out_train, comments=[f"symcal split of {args.data}: train ({how})"])
    campaign_to_csv(test, args.out_test, comments=[f"symcal split of {args.data}: test ({how})"])
    def rows(c):
        n_sp = len(c.spacing_rows)
        return f"{c.n_rows - n_sp} measurement rows + {n_sp} spacing rows"

    print(f"wrote {args.out_train} ({rows(train)}) and {args.out_test} ({rows(test)}); a "
          "spacing row goes to every side that holds both of its sockets")
    return EXIT_OK


def _motive_parser(isub) -> None:
    """``symcal import motive``."""
    s = isub.add_parser("motive", help="OptiTrack Motive CSV takes and the robot's joint logs "
                        "(tracker rows)")
    s.add_argument("--take", action="append", required=True, metavar="TAKE.csv",
                   help="a Motive CSV export (one per station; repeatable)")
    s.add_argument("--poses", action="append", required=True, metavar="LOG.csv",
                   help="its joint log: time_start,time_end,q1,...,qn [s in the take's clock, "
                        "deg; mm for a prismatic joint]")
    s.add_argument("--station", action="append", help="station name per take (default S1, ...)")
    s.add_argument("--units", choices=("millimeters", "centimeters", "meters"),
                   help="override the take's Length Units")
    s.add_argument("--min-frames", type=int, default=5,
                   help="frames an object must be seen in at a pose (default 5)")
    s.add_argument("--position-only", action="store_true",
                   help="rigid bodies as position targets (tracker rows) too")
    s.add_argument("--out", required=True, help="campaign CSV to write")
    s.set_defaults(func=cmd_import_motive,
                    files=FileRoles(inputs=("take", "poses"), outputs=("out",)))


def _urdf_parsers(sub) -> None:
    """``symcal urdf import | expand | export``."""
    s = sub.add_parser("urdf", help="URDF in: an exact MDH model of its joint chain")
    usub = s.add_subparsers(dest="urdf_command", required=True)
    s = usub.add_parser("import", help="convert the chain base -> tip of a URDF into a model TOML")
    s.add_argument("urdf", metavar="ROBOT.urdf", help="a URDF, or a xacro file (*.xacro)")
    add_urdf_source_options(s)
    s.add_argument("--tip", required=True, help="the tip link (e.g. ball_link)")
    s.add_argument("--base", help="the base link (default: the URDF's root)")
    s.add_argument("--tool", choices=("point", "frame"), default="point",
                   help="point: a ball or probe tip (3 offsets); frame: a camera or 6-D tool")
    s.add_argument("--name", help="model name (default: the URDF's name with its chain, "
                   "\"panda (panda_link0 -> ball_link)\", which urdf export reads back)")
    s.add_argument("--all", action="store_true",
                   help="mark every candidate parameter instead of the base parameters")
    s.add_argument("--check", type=int, default=1000,
                   help="random configurations for the FK check (default 1000)")
    s.add_argument("--out", required=True, help="model TOML to write")
    s.set_defaults(func=cmd_urdf_import,
                    files=FileRoles(inputs=("urdf",),
                                    outputs=("out",),
                                    positional=("urdf",)))
    s = usub.add_parser("expand", help="a xacro file expanded into a plain URDF")
    s.add_argument("urdf", metavar="ROBOT.urdf.xacro")
    add_urdf_source_options(s)
    s.add_argument("--out", required=True, help="the URDF to write")
    s.set_defaults(func=cmd_urdf_expand,
                   files=FileRoles(inputs=("urdf",), outputs=("out",), positional=("urdf",)))
    s = usub.add_parser("export", help="write a calibrated model into the URDF's joint origins")
    s.add_argument("--model", required=True, help="the calibrated model TOML (symcal solve "
                   "--model-out) of a model imported from --urdf")
    s.add_argument("--urdf", required=True, help="the original URDF (or xacro: the output is "
                   "then its expansion, a plain URDF)")
    add_urdf_source_options(s)
    s.add_argument("--tip", help="tip link of the chain (default: the one the model was "
                   "imported to, from its name, else ball_link)")
    s.add_argument("--base", help="base link of the chain (default: the model's, else the "
                   "URDF's root)")
    s.add_argument("--tool", choices=("point", "frame"),
                   help="the tip as a point or a frame (default: the model's [tool] kind)")
    s.add_argument("--out", required=True, help="the calibrated URDF to write")
    s.set_defaults(func=cmd_urdf_export,
                    files=FileRoles(inputs=("model", "urdf"),
                                    outputs=("out",)))


def add_parsers(sub) -> None:
    _urdf_parsers(sub)
    s = sub.add_parser("import", help="other people's data into a campaign")
    isub = s.add_subparsers(dest="import_command", required=True)
    s = isub.add_parser("mukca", help="MUKCa joint logs (<position>/hole_h.csv, radians)")
    s.add_argument("folder", metavar="DATA_DIR")
    s.add_argument("--spacing", type=float, default=50.0,
                   help="socket spacing of each plate [mm] (default 50)")
    s.add_argument("--out", required=True, help="campaign CSV to write")
    s.set_defaults(func=cmd_import_mukca,
                    files=FileRoles(inputs=("folder",),
                                    outputs=("out",),
                                    positional=("folder",)))

    _motive_parser(isub)

    s = sub.add_parser("split", help="split a campaign into train and test rows")
    s.add_argument("data", metavar="CAMPAIGN.csv")
    s.add_argument("--train", type=float, default=None,
                   help="fraction of every socket's rows for training (default 0.7)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--leave-out", metavar="POSITION", help="hold this plate position out")
    s.add_argument("--fit-on", metavar="POSITION", help="train on this position only")
    s.add_argument("--out-train", required=True)
    s.add_argument("--out-test", required=True)
    s.set_defaults(func=cmd_split,
                    files=FileRoles(inputs=("data",),
                                    outputs=("out_train", "out_test"),
                                    positional=("data",)))

    s = sub.add_parser("evaluate", help="held-out: contact consistency, spacing, tracker error")
    s.add_argument("--model", help="model TOML (or a built-in name)")
    s.add_argument("--urdf", help="a URDF (or xacro) instead of a model")
    add_urdf_source_options(s)
    s.add_argument("--tip", default="ball_link", help="tip link of --urdf (ball_link)")
    s.add_argument("--base", help="base link of --urdf")
    s.add_argument("--data", required=True, help="campaign CSV (held-out rows)")
    s.add_argument("--result", help="the result JSON: with the nominal --model, the "
                   "calibration it holds is evaluated (tracker rows: also its targets, stations)")
    s.add_argument("--json", help="write the figures here")
    s.set_defaults(func=cmd_evaluate,
                    files=FileRoles(inputs=("model", "urdf", "data", "result"),
                                    outputs=("json",)))
