"""Closed loop: simulate a campaign, render every pose's image, measure it, solve.

1. A campaign is simulated in the paper's setting (centring noise
   sigma = 0.02 mm): each row's x, y, z is where the sphere sits in the camera
   frame for that pose.
2. Every row's image is rendered with the sphere there (image noise 2 grey
   levels, a distorting lens), measured by the vision pipeline, and the
   campaign is solved from the measured centres.
3. The same campaign is solved from the simulated values directly.

Both solves see the same 0.02 mm noise; the vision one adds its own error.
The two are compared parameter by parameter against the truth. A second,
stricter comparison solves the images of a noise-free campaign (vision error
only) against white Gaussian noise of the same rms.

    MPLBACKEND=Agg python studies/closed_loop_vision.py [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _common import parse

from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import load_model
from symcal.sim.simulate import SimulationSettings, add_noise, simulate_campaign
from symcal.vision.camera import Camera
from symcal.vision.detect import measure_sphere
from symcal.vision.render import render_sphere

D = 25.4


def measure_all(campaign, cam, rng, noise):
    from tqdm import tqdm

    out = np.empty_like(campaign.xyz)
    for i in tqdm(range(campaign.n_rows), desc="render + measure", unit="image", leave=False):
        m = measure_sphere(render_sphere(cam, campaign.xyz[i], D, noise_sigma=noise, rng=rng), cam, D)
        if not m.ok:
            raise SystemExit(f"row {i}: {m.status}")
        out[i] = m.xyz
    return out


def compare(title, ident, truth, a, b, opts, labels):
    ra, rb = ident.solve(opts, xyz=a), ident.solve(opts, xyz=b)
    rows = []
    print(f"\n{title}")
    print(f"{'parameter':<10}{'true':>11}" + "".join(f"{l + ' err':>14}{'z':>7}" for l in labels))
    for n in ident.names:
        t = truth.deviations[n]
        e = [r.parameters[n]["deviation"] - t for r in (ra, rb)]
        z = [ei / r.parameters[n]["std"] for ei, r in zip(e, (ra, rb))]
        rows.append({"name": n, "true": t, "error": e, "z": z})
        print(f"{n:<10}{t:>+11.5f}" + "".join(f"{ei:>+14.2e}{zi:>+7.2f}" for ei, zi in zip(e, z)))
    for k, (label, r) in enumerate(zip(labels, (ra, rb))):
        e = np.array([abs(row["error"][k]) for row in rows])
        z = np.array([row["z"][k] for row in rows])
        print(f"{label}: success {r.success}; rms error/std {np.sqrt(np.mean(z ** 2)):.2f}, max "
              f"|error/std| {np.max(np.abs(z)):.2f}, max |error| {e.max():.2e} (mm or deg)")
    return rows


def main(argv=None):
    args = parse(__doc__, argv, noise=(float, 2.0, "image noise [grey levels]"))
    model = load_model("tx60")
    cam = Camera.ideal(dist=(-0.08, 0.04, 0.0008, -0.0006))
    rng = np.random.default_rng(args.seed)
    result = {}

    # 1. The paper's setting: sigma 0.02 mm, measured through the images.
    noisy, truth = simulate_campaign(model, None, SimulationSettings(seed=args.seed))
    measured = measure_all(noisy, cam, rng, args.noise)
    err = measured - noisy.xyz
    print(f"vision error on {noisy.n_rows} images of the sigma-0.02 campaign: lateral rms "
          f"{np.sqrt(np.mean(err[:, :2] ** 2)):.5f} mm, z rms {np.sqrt(np.mean(err[:, 2] ** 2)):.5f} mm")
    ident = Identification(model, noisy)
    result["paper_setting"] = compare("campaign with 0.02 mm centring noise: through the images "
                                      "vs the simulated values", ident, truth, measured, noisy.xyz,
                                      SolveOptions(), ["vision", "simulated"])

    # 2. Vision error alone against white noise of the same rms.
    # Same seed, no noise: the same poses (the noise is drawn after them).
    clean, _ = simulate_campaign(model, None, SimulationSettings(seed=args.seed, sigma=0, sigma_z=0))
    assert np.array_equal(clean.q, noisy.q)
    measured = measure_all(clean, cam, rng, args.noise)
    err = measured - clean.xyz
    s_xy, s_z = np.sqrt(np.mean(err[:, :2] ** 2)), np.sqrt(np.mean(err[:, 2] ** 2))
    print(f"\nvision error alone: lateral rms {s_xy:.5f} mm, z rms {s_z:.5f} mm")
    result["vision_only"] = compare(
        "noise-free campaign: vision error alone vs white noise of the same rms", ident, truth,
        measured, add_noise(clean, s_xy, s_z, np.random.default_rng(args.seed + 1)),
        SolveOptions(sigma_point=s_xy), ["vision", "white noise"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "closed_loop_vision.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
