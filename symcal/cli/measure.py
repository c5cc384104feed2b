"""``symcal measure`` and ``symcal camera calibrate``: sphere centres from images, and the camera."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ._common import EXIT_NOT_CONVERGED, EXIT_OK, _floats, _warn
from ._paths import FileRoles

#: OpenCV's distortion coefficients, in its order.
DISTORTION_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4",
                    "tx", "ty")


def cmd_measure(args) -> int:
    from ..measurements.campaign_csv import campaign_to_csv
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
    settings = DetectSettings(z_range=(lo, hi), max_std_mm=args.max_std)
    results = measure_images(args.images, camera, args.diameter, settings)
    failed = [(n, m) for n, m in results if not m.ok]
    for n, m in failed:
        _warn(f"{n}: {_why(m, settings)}")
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


def _why(m, settings) -> str:
    """The status of a measurement that is not ``ok``, with the figure behind it."""
    import math

    if m.status == "low contrast" and math.isfinite(m.contrast):
        return (f"low contrast (the rim's step against the table is {m.contrast:.0f} grey "
                f"levels, at least {settings.min_contrast:.0f} needed: where the sphere's limb "
                "fades into the table its silhouette cannot be placed; light the rim, e.g. "
                "a backlight, or a table darker or brighter than the limb)")
    if m.status == "blurred" and math.isfinite(m.blur_px):
        return f"blurred (the rim's blur is {m.blur_px:.1f} px sd)"
    return m.status


def cmd_camera_calibrate(args) -> int:
    from ..vision.boards import board_from_spec
    from ..vision.calibrate import calibrate_camera, write_camera_file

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
    sd = r.std
    print(f"fx {K[0, 0]:.3f} ± {sd['fx']:.3f}  fy {K[1, 1]:.3f} ± {sd['fy']:.3f}  "
          f"cx {K[0, 2]:.3f} ± {sd['cx']:.3f}  cy {K[1, 2]:.3f} ± {sd['cy']:.3f} px (1 std); "
          "distortion " + " ".join(f"{k} {v:+.5g}" for k, v in zip(DISTORTION_NAMES, d)))
    if r.rms_px > 1.0:
        _warn(f"reprojection RMS {r.rms_px:.2f} px is high: check the board spec "
              f"({args.board}: inner corners and square size) and the focus")
    write_camera_file(r.camera, args.out, comment=f"symcal camera calibrate, board {args.board}, "
                      f"{len(r.per_view_rms_px)} views, RMS {r.rms_px:.4f} px")
    print(f"wrote {args.out}")
    return EXIT_NOT_CONVERGED if r.failed else EXIT_OK


def add_parsers(sub) -> None:
    """The ``measure`` and ``camera`` subcommands."""
    s = sub.add_parser("measure", help="sphere centres from images (OpenCV)")
    s.add_argument("--camera", required=True, help="OpenCV calibration file (YAML or JSON)")
    s.add_argument("--diameter", type=float, required=True, help="sphere diameter [mm]")
    s.add_argument("images", nargs="+", metavar="IMAGE")
    s.add_argument("--out", required=True,
                   help="measurement CSV, or with --poses the campaign CSV for symcal solve")
    s.add_argument("--poses", help="CSV image,kind,group,q1..qn,length to join the images to")
    s.add_argument("--standoff-range", default="30:2000", metavar="LOW:HIGH",
                   help="plausible stand-offs [mm]; other apparent sizes are rejected")
    s.add_argument("--max-std", type=float, default=0.015,
                   help="status 'uncertain' above this predicted lateral std of a centre [mm] "
                        "(default 0.015: three std inside the 0.05 mm of a gross error)")
    s.set_defaults(func=cmd_measure,
                    files=FileRoles(inputs=("camera", "images", "poses"),
                                    outputs=("out",),
                                    positional=("images",)))

    s = sub.add_parser("camera", help="camera tools: calibrate from chessboard or ChArUco views")
    csub = s.add_subparsers(dest="camera_command", required=True)
    s = csub.add_parser("calibrate", help="intrinsics and distortion from chessboard or ChArUco "
                                          "images (OpenCV), written as OpenCV's FileStorage file")
    s.add_argument("--board", required=True, metavar="SPEC",
                   help="chessboard:COLSxROWS:SQUARE_MM with the inner-corner counts, e.g. "
                        "chessboard:9x6:25; or charuco:COLSxROWS:SQUARE_MM:MARKER_MM[:DICT]"
                        "[:legacy] with the square counts, e.g. charuco:10x7:30:22:5X5_100 "
                        "(DICT default 6X6_250; legacy: OpenCV < 4.6 and calib.io boards)")
    s.add_argument("images", nargs="+", metavar="IMAGE")
    s.add_argument("--out", required=True, help="camera file to write (.yaml or .json)")
    s.add_argument("--k3", action="store_true", help="also estimate the radial term k3")
    s.set_defaults(func=cmd_camera_calibrate,
                    files=FileRoles(inputs=("images",),
                                    outputs=("out",),
                                    positional=("images",)))
