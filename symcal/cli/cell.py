"""``symcal camera handeye``, ``symcal locate`` and ``symcal example-cell``: the camera on
the flange, the spheres, and example inputs of a cell.

``camera handeye`` joins the ``camera`` group that :mod:`symcal.cli.measure`
creates (the groups are assembled in order, this one after it).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..measurements.units import check_joint_units
from ._common import EXIT_NOT_CONVERGED, EXIT_OK, _warn
from ._paths import FileRoles

#: A sphere whose images' centres (in the base frame, on the nominal arm) spread by more than
#: this share of the distance they see it from is not one sphere: an uncalibrated arm's and
#: mount's errors move it by a few mm at a stand-off of a few hundred (2-6% in
#: ``symcal example-cell``, whose nominal arm is off); a quarter is a wrong diameter (the
#: distance scales with it: 10 times gives 80%), camera file, hand-eye or joint unit.
SPREAD_SHARE = 0.25


def _images_exist(images):
    missing = [p for p in images if not Path(p).is_file()]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise InputError(f"{missing[0]}: no such image file{more}")


def cmd_camera_handeye(args) -> int:
    from ..kinematics.chain import Chain
    from ..kinematics.model_toml import load_model, model_to_toml
    from ..vision.boards import board_from_spec
    from ..vision.camera import camera_from_file
    from ..vision.handeye import hand_eye
    from ..vision.handeye_io import (handeye_to_dict, model_with_mount, read_joints,
                                     views_from_images, write_handeye_json)

    model = load_model(args.model)
    arm, p_file, arm_cov = model, None, None
    focal_std = _focal_std(args)
    if args.result or args.calibrated:
        from ._common import _calibrated

        arm, _, _ = _calibrated(args, model)  # the flange of the calibrated arm
        p_file = arm.nominal_vector()
        if args.result:
            from ..fit.result import result_from_json

            arm_cov = result_from_json(args.result).covariance  # the arm's own uncertainty
    board = board_from_spec(args.board)
    camera = camera_from_file(args.camera)
    _images_exist(args.images)
    joints = read_joints(args.joints, model.n_joints)
    check_joint_units(list(joints.values()) or [[0.0] * model.n_joints], model, args.joints)
    views, failed = views_from_images(args.images, joints, board, camera)
    for why in failed:
        _warn(why)
    r = hand_eye(views, camera, arm, p_file, corner_noise=args.corner_noise,  # its own terms
                 focal_std=focal_std, arm_cov=arm_cov)
    data = handeye_to_dict(r, arm, Chain(model).tool_transform())
    tool, sd = data["tool"], data["tool"]["std"]
    vals = {k: v for k, v in tool.items() if k not in ("std", "along_mm")}
    _print_handeye(r, data, len(args.images))
    write_handeye_json(data, args.out)
    print(f"wrote {args.out}")
    if args.camera_out:
        from ..vision.calibrate import write_camera_file

        write_camera_file(r.camera, args.camera_out,
                          comment=f"{args.camera} with the focal lengths of symcal camera handeye")
        print(f"wrote {args.camera_out}")
    if r.verdict == "poor views":
        print(f"verdict: poor views: {r.reason}")
        if args.out_model:
            _warn(f"{args.out_model} not written: the views do not determine the mount")
        return EXIT_NOT_CONVERGED
    if args.out_model:
        n = model.n_joints  # on a calibrated arm: the roll and the stand-off held by a prior
        prior = {k: sd[k] for k in (f"theta{n + 1}", f"d{n + 1}")} if p_file is not None else None
        cell = model_with_mount(model, vals, free_roll=p_file is None and r.verdict == "arm errors",
                                prior=prior)
        model_to_toml(cell, args.out_model, header=(
            f"{model.name} with the camera mount of symcal camera handeye ({args.out}):\n"
            f"{len(views)} board views, rms {r.rms_px:.3f} px; std "
            + " ".join(f"{k} {sd[k]:.4f}" for k in vals)
            + f"\noptical centre {tool['along_mm']:+.3f} mm along the optical axis from the tool "
              "origin"))
        print(f"wrote {args.out_model}")
    if abs(tool["along_mm"]) > 50:
        _warn(f"the optical centre lies {tool['along_mm']:+.1f} mm along the optical axis from "
              "the [tool] origin: the camera's roll is far from its offset's direction")
    if r.verdict != "ok":
        print(f"verdict: {r.verdict}: {r.reason}")
        return EXIT_NOT_CONVERGED
    print("verdict: ok")
    return EXIT_OK


def _print_handeye(r, data, n_images) -> None:
    """The hand-eye step's table: methods, mount, model values, views, focal lengths."""
    tool, sd = data["tool"], data["tool"]["std"]
    print(f"{len(r.per_view_rms_px)} of {n_images} views; reprojection rms {r.rms_px:.3f} px "
          f"(corner noise {r.sigma_px:.3f} px); start: {r.start} (OpenCV)")
    print("method       rotation    translation  rms px   (against the refined mount)")
    for m, v in sorted(r.methods.items(), key=lambda kv: kv[1]["rms_px"]):
        print(f"  {m:<10} {v['rotation_deg']:8.4f} deg {v['translation_mm']:8.4f} mm "
              f"{v['rms_px']:7.3f}")
    st = r.std
    print(f"mount: xyz {' '.join(f'{v:.3f}' for v in r.X[:3, 3])} mm ± "
          f"{st['x']:.3f} {st['y']:.3f} {st['z']:.3f}; rotation ± {st['rx']:.4f} {st['ry']:.4f} "
          f"{st['rz']:.4f} deg (1 std, flange frame, the arm's uncertainty in it)")
    vals = {k: v for k, v in tool.items() if k not in ("std", "along_mm")}
    print("model: " + "  ".join(f"{k} = {v:.4f} ± {sd[k]:.4f}" for k, v in vals.items())
          + f"; optical centre {tool['along_mm']:+.2f} mm along the axis from the tool origin")
    if "from_nominal" in data:
        fn = data["from_nominal"]
        print(f"off the model's nominal tool by {fn['translation_mm']:.2f} mm and "
              f"{fn['rotation_deg']:.3f} deg")
    print(f"views: spread {' '.join(f'{v:.1f}' for v in r.spread_deg)} deg about the principal "
          f"axes; condition {r.condition:.3g}")
    if "focal" in data:
        f = data["focal"]
        print(f"focal lengths: fx {f['fx']:.3f} ± {f['fx_std']:.3f}  fy {f['fy']:.3f} ± "
              f"{f['fy_std']:.3f} px (camera file {f['fx'] - f['fx_change']:.3f}, "
              f"{f['fy'] - f['fy_change']:.3f}; --camera-out writes them)")


def _focal_std(args):
    """``--focal-std FX [FY]`` [px] as a pair, None when not given; checked."""
    import math

    if args.focal_std is None:
        if args.camera_out:
            raise InputError("--camera-out needs --focal-std (the focal lengths are refined "
                             "only with their std)")
        return None
    v = list(args.focal_std)
    if len(v) > 2 or not all(math.isfinite(x) and x > 0 for x in v):
        raise InputError(f"--focal-std: expected one or two positive std [px] (fx, fy), got "
                         f"{' '.join(map(str, v))}")
    return (v[0], v[-1])


def _check_not_mounted(model, he, model_path, handeye_path) -> None:
    """InputError when `model` already carries the hand-eye's mount (``camera handeye
    --out-model`` wrote it: each of the mount's values is the model's, to 1e-6): locate puts
    the mount on the model's flange, so it would count twice."""
    tool = (he.get("data") or {}).get("tool") or {}
    vals = {k: v for k, v in tool.items() if k not in ("std", "along_mm")
            and isinstance(v, (int, float)) and k in model.parameter_names}
    if vals and all(abs(model.value(k) - v) <= 1e-6 * max(1.0, abs(v)) for k, v in vals.items()):
        raise InputError(f"{model_path} already carries the camera mount of {handeye_path} "
                         f"({', '.join(vals)} are its values): locate adds the mount to the "
                         "arm's flange, so give the model of the arm the hand-eye was found on")


def cmd_locate(args) -> int:
    from ..kinematics.chain import Chain
    from ..kinematics.model_toml import load_model
    from ..vision.camera import camera_from_file
    from ..vision.handeye_io import read_handeye_json, read_joints
    from ..vision.locate import locate_sphere
    from ..vision.measure import measure_images

    if not args.diameter > 0:
        raise InputError(f"--diameter must be positive, got {args.diameter}")
    model = load_model(args.model)
    camera = camera_from_file(args.camera)
    he = read_handeye_json(args.handeye)
    if he["verdict"] == "poor views":
        raise InputError(f"{args.handeye}: verdict 'poor views': the mount is not "
                         "determined (take the views it asks for)")
    if he["verdict"] != "ok":
        _warn(f"{args.handeye}: verdict {he['verdict']!r}: the centres carry the arm's errors "
              "(a start for plan; the solve finds the spheres itself)")
    _check_not_mounted(model, he, args.model, args.handeye)
    _images_exist(args.images)
    joints = read_joints(args.joints, model.n_joints, groups=True)
    check_joint_units([q for q, _ in joints.values()] or [[0.0] * model.n_joints], model,
                      args.joints)
    results = measure_images(args.images, camera, args.diameter)
    by_group = {}
    for name, m in results:
        key = Path(name).name
        if key not in joints:
            _warn(f"{name}: no row in {args.joints}")
            continue
        if not m.ok:
            _warn(f"{name}: {m.status}")
            continue
        q, g = joints[key]
        by_group.setdefault(g, []).append((q, m))
    if not by_group:
        raise InputError("no image was measured and matched to a row of the joints file; "
                         "nothing written")
    unseen = sorted({g for _, g in joints.values()} - set(by_group))
    if unseen:
        _warn(f"{args.joints} lists sphere(s) {', '.join(unseen)}, of which no image was "
              "given and measured: not located")
    chain = Chain(model)
    rows, bad = [], []
    for g, items in by_group.items():
        F = chain.flange_pose(np.array([q for q, _ in items]))
        loc = locate_sphere(np.array([m.xyz for _, m in items]),
                            np.array([m.std_xyz for _, m in items]), F, he["X"], he["cov"], g)
        print(f"{g}: {' '.join(f'{v:9.3f}' for v in loc.centre)} mm ± "
              f"{' '.join(f'{v:.3f}' for v in loc.std)} (1 std) from {loc.n_images} images; "
              f"spread {loc.spread_mm:.3f} mm (the arm's and the mount's errors)")
        standoff = float(np.median([np.linalg.norm(m.xyz) for _, m in items]))
        if loc.spread_mm > SPREAD_SHARE * standoff:
            bad.append(g)
            _warn(f"sphere {g}: its images put the centre {loc.spread_mm:.1f} mm apart (RMS), "
                  f"{loc.spread_mm / standoff:.0%} of the {standoff:.0f} mm they see it from: "
                  "they do not agree on one sphere (the --diameter, the camera file, the "
                  "hand-eye or the joints are wrong: a unit? joints in radians?); not written")
            continue
        rows.append(f"{g}," + ",".join(f"{v:.4f}" for v in loc.centre) + ","
                    + ",".join(f"{v:.4f}" for v in loc.std))
    if not rows:
        print("verdict: inconsistent: no sphere's images agree on its centre; nothing written")
        return EXIT_NOT_CONVERGED
    from .._io import atomic_write

    with atomic_write(args.out) as fh:
        fh.write(f"# sphere centres in the base frame [mm] from symcal locate ({args.handeye})\n")
        fh.write("name,x,y,z,std_x,std_y,std_z\n" + "\n".join(rows) + "\n")
    print(f"wrote {args.out} (for symcal plan --spheres)"
          + (f"; not {', '.join(bad)}" if bad else ""))
    return EXIT_NOT_CONVERGED if bad else EXIT_OK


def cmd_example_cell(args) -> int:
    from .._io import staged_folder
    from ..sim.cell_example import record_planned_images, write_cell_example

    with staged_folder(args.out, args.force) as stage:  # together, at the end of the run
        written = (record_planned_images(args.record, stage, args.seed) if args.record
                   else write_cell_example(stage, args.seed))
    if args.record:
        print(f"wrote {len(written)} images in {args.out}/: the example cell's robot ran "
              f"{args.record}")
        return EXIT_OK
    print(f"wrote {len(written)} files in {args.out}/: board/ (hand-held chessboard views), "
          "handeye/ and handeye_joints.csv (the board seen from the robot), locate/ and "
          "locate_joints.csv (views of each sphere), cell_truth.json")
    return EXIT_OK


def _camera_subparsers(sub):
    camera = sub.choices["camera"]
    return next(a for a in camera._actions if isinstance(a, argparse._SubParsersAction))


def add_parsers(sub) -> None:
    """``camera handeye`` (into the camera group) and ``locate``."""
    csub = _camera_subparsers(sub)
    s = csub.add_parser("handeye", help="the camera's pose on the flange (and the board's in "
                                        "the base frame) from board views with their joints")
    s.add_argument("--model", required=True, help="robot model: a built-in name (tx60) or a "
                                                  "model TOML file (its arm, nominal)")
    s.add_argument("--camera", required=True, help="camera file of symcal camera calibrate")
    s.add_argument("--board", required=True, metavar="SPEC",
                   help="the board, as for camera calibrate (chessboard:9x6:25, charuco:...)")
    s.add_argument("--joints", required=True,
                   help="CSV image,q1..qn: the joint angles [deg] of every view")
    s.add_argument("images", nargs="+", metavar="IMAGE")
    s.add_argument("--out", required=True, help="hand-eye result JSON to write")
    s.add_argument("--out-model", help="the model with the mount as its [tool], TOML to write")
    s.add_argument("--result", help="result JSON of symcal solve: the views' flange on the "
                                    "calibrated arm (the second pass)")
    s.add_argument("--calibrated", help="calibrated model TOML (instead of --result)")
    s.add_argument("--force", action="store_true", help="use a result that is not 'calibrated'")
    s.add_argument("--focal-std", type=float, nargs="+", metavar="PX",
                   help="std of the camera file's fx [fy] [px], as camera calibrate prints "
                        "them: the focal lengths are refined with the mount (the arm's motion "
                        "fixes the scale that puts the camera along its axis)")
    s.add_argument("--camera-out", help="camera file to write with the refined focal lengths "
                                        "(measure the spheres with it)")
    s.add_argument("--corner-noise", type=float, default=0.3, metavar="PX",
                   help="corner noise of a sharp board [px] the views are judged at (default "
                        "0.3); more scatter than twice it: verdict 'arm errors'")
    s.set_defaults(func=cmd_camera_handeye,
                   files=FileRoles(inputs=("camera", "joints", "images", "result", "calibrated"),
                                   outputs=("out", "out_model", "camera_out"),
                                   positional=("images",)))
    s = sub.add_parser("locate", help="sphere centres in the base frame from a few images each "
                                      "(the nominal arm, the hand-eye mount)")
    s.add_argument("--model", required=True, help="robot model (its arm, nominal)")
    s.add_argument("--camera", required=True, help="camera file of symcal camera calibrate")
    s.add_argument("--handeye", required=True, help="result JSON of symcal camera handeye")
    s.add_argument("--diameter", type=float, required=True, help="sphere diameter [mm]")
    s.add_argument("--joints", required=True,
                   help="CSV image,group,q1..qn: the sphere (group) and joints of every image")
    s.add_argument("images", nargs="+", metavar="IMAGE")
    s.add_argument("--out", required=True, help="spheres CSV to write (name,x,y,z,std_x,"
                                                "std_y,std_z [mm]) for plan --spheres")
    s.set_defaults(func=cmd_locate,
                   files=FileRoles(inputs=("camera", "handeye", "joints", "images"),
                                   outputs=("out",), positional=("images",)))
    s = sub.add_parser("example-cell", help="example inputs of a camera cell from nothing: "
                       "board views, hand-eye views and sphere views with their joints")
    s.add_argument("--out", default=".", help="folder to write into (default: the current one)")
    s.add_argument("--force", action="store_true",
                   help="replace files of the same names in --out (without it, a folder that "
                        "holds other files of those names is refused)")
    s.add_argument("--seed", type=int, default=0, help="seed of the cell and the noise")
    s.add_argument("--record", metavar="POSES.csv", help="the example cell's robot runs this "
                   "pose file of plan --poses-out: its images into --out (the same --seed)")
    s.set_defaults(func=cmd_example_cell, files=FileRoles(inputs=("record",), folders=("out",)))
