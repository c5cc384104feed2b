"""``symcal urdf``, ``symcal import``, ``symcal split`` and ``symcal evaluate``: real robots."""

from __future__ import annotations

import json
from pathlib import Path

from ._paths import FileRoles
from ._common import EXIT_OK, _warn
from ..errors import InputError


def cmd_urdf_import(args) -> int:
    import numpy as np

    from ..kinematics.chain import Chain
    from ..kinematics.model_toml import model_to_toml
    from ..robots.urdf import model_from_urdf
    from ..analysis.selection import select_identified

    if Path(args.out).resolve() == Path(args.urdf).resolve():
        raise InputError(f"--out {args.out} is the input URDF")
    model, ch = model_from_urdf(args.urdf, args.tip, args.base, tool=args.tool, name=args.name)
    if not args.all:
        model, b = select_identified(model)
        red = ", ".join(sorted(b["redundant"]))
    rng = np.random.default_rng(0)
    q = rng.uniform(model.limits[:, 0], model.limits[:, 1], (args.check, model.n_joints))
    T_model = Chain(model).tool_pose(q)
    T_urdf = ch.fk(q)  # the URDF's own origins and axes, not the MDH conversion
    err = float(np.max(np.linalg.norm(T_model[:, :3, 3] - T_urdf[:, :3, 3], axis=1)))
    rot = float(np.max(np.abs(T_model[:, :3, :3] - T_urdf[:, :3, :3]))) if args.tool == "frame" \
        else None
    header = (f"Imported by symcal from {args.urdf} ({ch.base} -> {ch.tip}, tool {args.tool}).\n"
              f"Joints: {', '.join(ch.joints)}.\n"
              f"Largest FK difference against the URDF over {args.check} random configurations: "
              f"{err:.3g} mm.")
    if not args.all:
        header += f"\nNot identified (redundant for contact data with free sockets): {red}."
    model_to_toml(model, args.out, header=header)
    print(f"{len(ch.joints)} revolute joints ({', '.join(ch.joints)}), tool {args.tool}; "
          f"{len(model.identified)} parameters identified")
    if not args.all:
        print(f"not identified (redundant for contact data with free socket centres): {red}")
    print(f"largest FK difference, URDF against model, over {args.check} random configurations: "
          f"{err:.3g} mm" + (f", rotation {rot:.3g}" if rot is not None else ""))
    if model.masses:
        print(f"masses for --nongeometric compliance: {len(model.masses)} <inertial> elements, "
              f"{sum(m[1] for m in model.masses):.3g} kg on the moving links")
    print(f"wrote {args.out}")
    return EXIT_OK


def cmd_urdf_export(args) -> int:
    import numpy as np

    from ..kinematics.chain import Chain
    from ..use.compensate import check_compatible
    from ..kinematics.model_toml import load_model
    from ..robots.urdf import chain_from_urdf, model_from_urdf
    from ..robots.urdf_export import export_urdf, joint_errors_path, write_joint_errors

    side = joint_errors_path(args.out)
    for role, p in (("--urdf", args.urdf), ("--model", args.model)):
        for what, path in (("--out", args.out), (f"the joint-error file {side}", side)):
            if Path(path).resolve() == Path(p).resolve():
                raise InputError(f"{what} is the same file as {role} ({p})")
    full = load_model(args.model)
    calibrated = full.geometric()
    nominal, ch = model_from_urdf(args.urdf, args.tip, args.base, tool=args.tool)
    if calibrated.n_joints != nominal.n_joints:
        raise InputError(f"{args.model}: {calibrated.n_joints} joints, but the chain "
                         f"{ch.base} -> {ch.tip} of {args.urdf} has {nominal.n_joints}")
    check_compatible(nominal, calibrated, f"{args.model} (against {args.urdf}, --tool {args.tool})")
    info = export_urdf(nominal, calibrated, args.urdf, args.out, args.tip, args.base, args.tool)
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
    print(f"largest FK difference, exported URDF against {args.model}, over 200 random "
          f"configurations: {err:.3g} mm")
    return EXIT_OK


def cmd_import_mukca(args) -> int:
    from ..measurements.campaign_csv import campaign_to_csv
    from ..measurements.importers.mukca import campaign_from_mukca

    c, comments = campaign_from_mukca(args.folder, args.spacing)
    campaign_to_csv(c, args.out, comments=comments)
    n = int((c.kind == "contact").sum())
    print(f"wrote {args.out}: {n} contact rows in {len(c.contact_groups)} sockets, "
          f"{len(c.spacing_rows)} spacings of {args.spacing} mm, {c.n_joints} joints")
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


def cmd_evaluate(args) -> int:
    from .._io import atomic_write
    from ..measurements.campaign_csv import campaign_from_csv
    from ..use.evaluate import evaluate_contacts
    from ..kinematics.model_toml import load_model

    if args.model is not None and args.urdf is not None:
        raise InputError("give only one of --model MODEL.toml and --urdf ROBOT.urdf")
    if args.model is None and args.urdf is None:
        raise InputError("give --model MODEL.toml or --urdf ROBOT.urdf (with --tip)")
    if args.urdf:
        from ..robots.urdf import model_from_urdf
        model, _ = model_from_urdf(args.urdf, args.tip, args.base, tool="point")
    else:
        model = load_model(args.model)
    c = campaign_from_csv(args.data, n_joints=model.n_joints)
    e = evaluate_contacts(model, c)
    from ..fit.belongs import calibration_record
    e["calibration"] = calibration_record(model, args.model or args.urdf)  # what was judged
    print(f"{'socket':<24}{'rows':>6}{'rms [mm]':>11}")
    for g, v in e["per_socket"].items():
        print(f"{g:<24}{v['rows']:>6}{v['rms_mm']:>11.4f}")
    print(f"consistency (pooled RMS of |x - mean|): {e['consistency_rms_mm']:.4f} mm over "
          f"{e['rows']} rows")
    for g, v in e["spacing"].items():
        print(f"spacing error {g}: {v:.4f} mm")
    if e["spacing_mean_mm"] is not None:
        print(f"mean spacing error: {e['spacing_mean_mm']:.4f} mm")
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump(e, fh, indent=2)
        print(f"wrote {args.json}")
    return EXIT_OK


def add_parsers(sub) -> None:
    s = sub.add_parser("urdf", help="URDF in: an exact MDH model of a revolute chain")
    usub = s.add_subparsers(dest="urdf_command", required=True)
    s = usub.add_parser("import", help="convert the chain base -> tip of a URDF into a model TOML")
    s.add_argument("urdf", metavar="ROBOT.urdf")
    s.add_argument("--tip", required=True, help="the tip link (e.g. ball_link)")
    s.add_argument("--base", help="the base link (default: the URDF's root)")
    s.add_argument("--tool", choices=("point", "frame"), default="point",
                   help="point: a ball or probe tip (3 offsets); frame: a camera or 6-D tool")
    s.add_argument("--name", help="model name")
    s.add_argument("--all", action="store_true",
                   help="mark every candidate parameter instead of the base parameters")
    s.add_argument("--check", type=int, default=1000,
                   help="random configurations for the FK check (default 1000)")
    s.add_argument("--out", required=True, help="model TOML to write")
    s.set_defaults(func=cmd_urdf_import,
                    files=FileRoles(inputs=("urdf",),
                                    outputs=("out",),
                                    positional=("urdf",)))
    s = usub.add_parser("export", help="write a calibrated model into the URDF's joint origins")
    s.add_argument("--model", required=True, help="the calibrated model TOML (symcal solve "
                   "--model-out) of a model imported from --urdf")
    s.add_argument("--urdf", required=True, help="the original URDF")
    s.add_argument("--tip", default="ball_link")
    s.add_argument("--base")
    s.add_argument("--tool", choices=("point", "frame"), default="point")
    s.add_argument("--out", required=True, help="the calibrated URDF to write")
    s.set_defaults(func=cmd_urdf_export,
                    files=FileRoles(inputs=("model", "urdf"),
                                    outputs=("out",)))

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

    s = sub.add_parser("evaluate", help="consistency and spacing error on contact rows")
    s.add_argument("--model", help="model TOML (or a built-in name)")
    s.add_argument("--urdf", help="a URDF instead of a model")
    s.add_argument("--tip", default="ball_link", help="tip link of --urdf (ball_link)")
    s.add_argument("--base", help="base link of --urdf")
    s.add_argument("--data", required=True, help="campaign CSV (held-out rows)")
    s.add_argument("--json", help="write the figures here")
    s.set_defaults(func=cmd_evaluate,
                    files=FileRoles(inputs=("model", "urdf", "data"),
                                    outputs=("json",)))
