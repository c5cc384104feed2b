"""Closed loop: simulate a campaign, render every pose's image, measure it, solve.

The same campaign is also solved from the simulated measurements with
Gaussian noise of the size the vision measurement actually showed, so the two
identifications can be compared parameter by parameter.

    MPLBACKEND=Agg python studies/closed_loop_vision.py [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from symcal.identify import Identification
from symcal.model import load_model
from symcal.simulate import SimulationSettings, add_noise, simulate_campaign
from symcal.vision.camera import Camera
from symcal.vision.detect import measure_sphere
from symcal.vision.render import render_sphere

D = 25.4


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="paper_figures")
    ap.add_argument("--noise", type=float, default=2.0, help="image noise [grey levels]")
    args = ap.parse_args(argv)
    from tqdm import tqdm

    model = load_model("tx60")
    clean, truth = simulate_campaign(model, None, SimulationSettings(sigma=0, sigma_z=0,
                                                                     seed=args.seed))
    cam = Camera.ideal(dist=(-0.08, 0.04, 0.0008, -0.0006))
    rng = np.random.default_rng(args.seed)
    measured = np.empty_like(clean.xyz)
    for i in tqdm(range(clean.n_rows), desc="render + measure", unit="image"):
        m = measure_sphere(render_sphere(cam, clean.xyz[i], D, noise_sigma=args.noise, rng=rng),
                           cam, D)
        if not m.ok:
            raise SystemExit(f"row {i}: {m.status}")
        measured[i] = m.xyz
    err = measured - clean.xyz
    s_xy = float(np.sqrt(np.mean(err[:, :2] ** 2)))
    s_z = float(np.sqrt(np.mean(err[:, 2] ** 2)))
    print(f"vision error over {clean.n_rows} images: lateral rms {s_xy:.5f} mm, z rms {s_z:.5f} mm")

    ident = Identification(model, clean)
    from symcal.identify import SolveOptions
    opts = SolveOptions(sigma_point=max(s_xy, 1e-6))
    r_vis = ident.solve(opts, xyz=measured)
    r_sim = ident.solve(opts, xyz=add_noise(clean, s_xy, s_z, np.random.default_rng(args.seed + 1)))
    rows = []
    print(f"{'parameter':<10}{'true':>11}{'vision err':>12}{'vision z':>10}{'sim err':>12}{'sim z':>8}")
    for n in ident.names:
        t = truth.deviations[n]
        ev = r_vis.parameters[n]["deviation"] - t
        es = r_sim.parameters[n]["deviation"] - t
        zv, zs = ev / r_vis.parameters[n]["std"], es / r_sim.parameters[n]["std"]
        rows.append({"name": n, "true": t, "vision_error": ev, "vision_z": zv, "sim_error": es,
                     "sim_z": zs})
        print(f"{n:<10}{t:>+11.5f}{ev:>+12.2e}{zv:>+10.2f}{es:>+12.2e}{zs:>+8.2f}")
    zv = np.array([r["vision_z"] for r in rows])
    zs = np.array([r["sim_z"] for r in rows])
    print(f"vision: success {r_vis.success}, rms error/std {np.sqrt(np.mean(zv ** 2)):.2f}, "
          f"max |error/std| {np.max(np.abs(zv)):.2f}")
    print(f"simulated noise: success {r_sim.success}, rms error/std {np.sqrt(np.mean(zs ** 2)):.2f}, "
          f"max |error/std| {np.max(np.abs(zs)):.2f}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "closed_loop_vision.json").write_text(json.dumps(
        {"vision_rms_xy_mm": s_xy, "vision_rms_z_mm": s_z, "parameters": rows}, indent=2))


if __name__ == "__main__":
    main()
