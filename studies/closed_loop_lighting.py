"""Closed loop under several lightings: simulate, render every image, measure, solve.

A TX60 campaign in the paper's setting (centring noise 0.02 mm) is simulated;
each row's image is rendered with the sphere where the simulation put it,
under a lighting of :mod:`vision_shading` (2048 x 1536 with distortion, noise
2 grey levels), and measured. The images measured ``ok`` become the campaign
(each row with its predicted std, groups left incomplete dropped), which is
solved. Every parameter's error is compared with its std: a calibration must
come back ``calibrated`` with every parameter within 4 std of the truth.

    MPLBACKEND=Agg python studies/closed_loop_lighting.py [--poses 50] [--pairs 10]
        [--lightings "flat disc;coaxial light + highlight"] [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _common import parse
from vision_shading import D, DIST, LIGHTINGS

from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import load_model
from symcal.sim.simulate import SimulationSettings, simulate_campaign
from symcal.vision.camera import Camera
from symcal.vision.detect import measure_sphere
from symcal.vision.measure import campaign_from_measurements
from symcal.vision.render import render_sphere

DEFAULT = ("flat disc;coaxial light + highlight;soft shading 10%, coaxial;"
           "soft shading 20%, side light;hard side light")


def closed_loop(model, campaign, truth, cam, kw, rng) -> dict:
    from tqdm import tqdm

    results = [(f"{i}.png", measure_sphere(render_sphere(cam, campaign.xyz[i], D, noise_sigma=2.0,
                                                         rng=rng, **kw), cam, D))
               for i in tqdm(range(campaign.n_rows), leave=False, unit="image")]
    return calibrate_from_images(model, campaign, truth, results)


def calibrate_from_images(model, campaign, truth, results) -> dict:
    """Solve the campaign of the images measured ``ok`` (``results``: ``(f"{row}.png",
    Measurement)`` per row of `campaign`) and score every parameter against `truth`."""
    poses = {f"{i}.png": (campaign.kind[i], campaign.group[i], campaign.q[i].tolist(),
                          float(campaign.length[i]), int(campaign.line[i]))
             for i in range(campaign.n_rows)}
    measured, _, dropped = campaign_from_measurements(results, poses)
    r = Identification(model, measured).solve(SolveOptions(sigma_point=0.02))
    z = {n: (p["deviation"] - truth.deviations[n]) / p["std"] for n, p in r.parameters.items()
         if p["std"]}
    if not z:
        raise SystemExit(f"the solve gave no standard deviations (verdict {r.verdict}, "
                         f"{measured.n_rows} rows): too few rows; use more --poses")
    worst = max(z, key=lambda n: abs(z[n]))
    return {"images": campaign.n_rows, "ok": int(sum(m.ok for _, m in results)),
            "rows_solved": int(measured.n_rows), "groups_dropped": len(dropped),
            "verdict": r.verdict, "max_abs_error_over_std": abs(z[worst]), "worst": worst,
            "rms_error_over_std": float(np.sqrt(np.mean(np.square(list(z.values()))))),
            "sigma_posterior": r.analysis["sigma_posterior"]}


def main(argv=None):
    args = parse(__doc__, argv, poses=(int, 50, "poses per sphere"), pairs=(int, 10, "gauge pairs"),
                 lightings=(str, DEFAULT, "names of vision_shading's lightings, separated by ;"))
    names = [n.strip() for n in args.lightings.split(";") if n.strip()]
    unknown = [n for n in names if n not in LIGHTINGS]
    if unknown:
        raise SystemExit(f"unknown lighting {unknown}; known: {list(LIGHTINGS)}")
    model = load_model("tx60")
    cam = Camera.ideal(dist=DIST)
    campaign, truth = simulate_campaign(model, None, SimulationSettings(
        seed=args.seed, poses_per_sphere=args.poses, n_pairs=args.pairs))
    rows = {}
    for name in names:
        rows[name] = closed_loop(model, campaign, truth, cam, LIGHTINGS[name],
                                 np.random.default_rng(args.seed))
        r = rows[name]
        print(f"{name}: {r['ok']}/{r['images']} images ok, {r['rows_solved']} rows solved; "
              f"verdict {r['verdict']}, max |error/std| {r['max_abs_error_over_std']:.2f} "
              f"({r['worst']}), rms {r['rms_error_over_std']:.2f}, sigma factor "
              f"{r['sigma_posterior']:.2f}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "closed_loop_lighting.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
