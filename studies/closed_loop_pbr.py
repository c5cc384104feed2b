"""Closed loop through a path tracer: simulate a TX60 campaign, render every image with Mitsuba,
measure, solve.

As ``closed_loop_lighting.py``, but every row's image comes from the physically
based renderer of ``tests/data/pbr/render_pbr_set.py`` (Mitsuba 3, a ceramic
sphere, the example camera of ``symcal examples`` with its distortion), under one
of its lightings, instead of symcal's own analytic renderer. The images measured
``ok`` become the campaign (each row with its predicted std), which is solved; a
calibration must come back ``calibrated`` with every parameter within 4 std of
the truth.

Rendering needs Mitsuba (``pip install "symcal[pbr]"``, about 15 s an image on
one core: 25 min for the default 96 rows); it runs in `--render-python` (default:
this interpreter) and is skipped when `--images` already holds the renders of
the same centres. Not part of ``run_all.py``.

    python studies/closed_loop_pbr.py --images DIR [--lighting "backlight panel"]
        [--poses 20] [--pairs 8] [--seed 0] [--render-python PY] [--out paper_figures]
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from _common import parse
from closed_loop_lighting import calibrate_from_images

from symcal.kinematics.model_toml import load_model
from symcal.sim.simulate import SimulationSettings, simulate_campaign
from symcal.vision.camera import Camera
from symcal.vision.detect import measure_sphere

PBR = Path(__file__).resolve().parents[1] / "tests" / "data" / "pbr"
#: the renders' own random stream (noise, path tracing), apart from the simulation's
RENDER_SEED = 1


def renders(centres, folder: Path, lighting: str, python: str) -> dict:
    """The windows file of `folder`, rendering the images first unless they are there."""
    index = folder / "windows.json"
    if index.exists():
        meta = json.loads(index.read_text())
        same = (meta["lighting"] == lighting and len(meta["images"]) == len(centres)
                and np.allclose([r["centre_mm"] for r in meta["images"]], centres, atol=1e-9))
        if same:
            return meta
        raise SystemExit(f"{folder} holds renders of other centres or another lighting; "
                         "give an empty folder")
    folder.mkdir(parents=True, exist_ok=True)
    todo = folder / "centres_to_render.json"
    todo.write_text(json.dumps(np.asarray(centres).tolist()))
    subprocess.run([python, str(PBR / "render_pbr_set.py"), "--centres", str(todo),
                    "--lighting", lighting, "--out", str(folder), "--seed", str(RENDER_SEED)],
                   check=True)
    return json.loads(index.read_text())


def main(argv=None):
    import cv2

    args = parse(__doc__, argv, images=(str, "", "folder of the renders (made if empty)"),
                 lighting=(str, "backlight panel", "a lighting of render_pbr_set.py"),
                 poses=(int, 20, "poses per sphere"), pairs=(int, 8, "gauge pairs"),
                 render_python=(str, sys.executable, "a Python with mitsuba"))
    if not args.images:
        raise SystemExit("give --images DIR (the renders are kept there)")
    sys.path.insert(0, str(PBR))
    from render_pbr_set import CAMERA, DIAMETER, full_frame

    model = load_model("tx60")
    campaign, truth = simulate_campaign(model, None, SimulationSettings(
        seed=args.seed, poses_per_sphere=args.poses, n_pairs=args.pairs))
    meta = renders(campaign.xyz, Path(args.images), args.lighting, args.render_python)
    cam = Camera(np.array(CAMERA["K"]), np.array(CAMERA["dist"]), CAMERA["width"],
                 CAMERA["height"])
    results, errors = [], []
    for k, row in enumerate(meta["images"]):
        crop = cv2.imread(str(Path(args.images) / row["image"]), cv2.IMREAD_GRAYSCALE)
        m = measure_sphere(full_frame(crop, row["offset_px"], seed=k), cam, DIAMETER)
        results.append((f"{k}.png", m))
        if m.ok:
            e, s = (m.xyz - campaign.xyz[k]) * 1000, np.asarray(m.std_xyz) * 1000
            errors.append((float(np.hypot(e[0], e[1])), float(abs(e[2])),
                           float(np.hypot(e[0], e[1]) / np.hypot(s[0], s[1])),
                           float(abs(e[2]) / s[2])))
    statuses = dict(Counter(m.status for _, m in results))
    if not errors:
        raise SystemExit(f"no image of {args.images} was measured ok ({statuses}): nothing to solve")
    fit = calibrate_from_images(model, campaign, truth, results)
    lat, dz, lat_z, dz_z = (np.array(v) for v in zip(*errors))
    out = {"lighting": args.lighting, "renderer": "mitsuba 3 (tests/data/pbr/render_pbr_set.py)",
           "statuses": statuses,
           "lateral_um": {"median": float(np.median(lat)), "worst": float(lat.max())},
           "depth_um": {"median": float(np.median(dz)), "worst": float(dz.max())},
           "worst_lateral_over_std": float(lat_z.max()), "worst_depth_over_std": float(dz_z.max()),
           **fit}
    print(f"{args.lighting}: {statuses}; lateral {out['lateral_um']['median']:.2f} / "
          f"{out['lateral_um']['worst']:.2f} µm (median / worst, worst {out['worst_lateral_over_std']:.2f} "
          f"std), depth {out['depth_um']['median']:.1f} / {out['depth_um']['worst']:.1f} µm (worst "
          f"{out['worst_depth_over_std']:.2f} std); {fit['rows_solved']} rows solved: verdict "
          f"{fit['verdict']}, max |error/std| {fit['max_abs_error_over_std']:.2f} ({fit['worst']}), "
          f"rms {fit['rms_error_over_std']:.2f}, sigma factor {fit['sigma_posterior']:.2f}")
    path = Path(args.out)
    path.mkdir(parents=True, exist_ok=True)
    (path / "closed_loop_pbr.json").write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path / 'closed_loop_pbr.json'}")
    return out


if __name__ == "__main__":
    main()
