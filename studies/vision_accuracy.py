"""Vision accuracy on rendered images across the field, with and without distortion.

f = 2500 px, 2048 x 1536, D = 25.4 mm, stand-off 150-200 mm, image noise
sigma = 2 grey levels, centres up to 40% of the half-width off axis. Prints
the exact (cone) estimate's error beside the naive ellipse-centre estimate's,
and plots the naive bias against the off-axis distance.

    MPLBACKEND=Agg python studies/vision_accuracy.py [--images 40] [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _common import parse

from symcal.vision.camera import Camera
from symcal.vision.detect import measure_sphere
from symcal.vision.render import render_sphere

D = 25.4


def main(argv=None):
    args = parse(__doc__, argv, images=(int, 40, "images per lens"))
    from tqdm import tqdm

    rng = np.random.default_rng(args.seed)
    results = {}
    for label, dist in (("no distortion", (0, 0, 0, 0)),
                        ("k1 -0.08, k2 0.04, p1 0.0008, p2 -0.0006", (-0.08, 0.04, 0.0008, -0.0006))):
        cam = Camera.ideal(dist=dist)
        n = args.images
        z = rng.uniform(150, 200, n)
        off = rng.uniform(0, 0.4, n) * 1024 / 2500 * z
        ang = rng.uniform(0, 2 * np.pi, n)
        C = np.column_stack([off * np.cos(ang), 0.75 * off * np.sin(ang), z])
        err, naive, offaxis = [], [], []
        for k, c in enumerate(tqdm(C, desc=label, unit="image", leave=False)):
            m = measure_sphere(render_sphere(cam, c, D, bright=bool(k % 2), noise_sigma=2.0,
                                             rng=rng), cam, D)
            if not m.ok:
                raise SystemExit(f"{label}: image {k}: {m.status}")
            err.append(m.xyz - c)
            naive.append(m.naive_xyz - c)
            offaxis.append(np.hypot(c[0], c[1]) / c[2] * cam.f)
        err, naive = np.array(err), np.array(naive)
        rms = lambda e: (float(np.sqrt(np.mean(e[:, :2] ** 2))), float(np.sqrt(np.mean(e[:, 2] ** 2))))
        results[label] = {"lateral_rms_mm": rms(err)[0], "z_rms_mm": rms(err)[1],
                          "naive_lateral_rms_mm": rms(naive)[0], "naive_z_rms_mm": rms(naive)[1],
                          "offaxis_px": offaxis, "naive_lateral_mm": np.hypot(naive[:, 0], naive[:, 1]).tolist()}
        print(f"{label}: {n} images: exact lateral rms {rms(err)[0]:.5f} mm (<= 0.005), z rms "
              f"{rms(err)[1]:.4f} mm (<= 0.05); naive ellipse centre: lateral rms {rms(naive)[0]:.4f} mm, "
              f"z rms {rms(naive)[1]:.3f} mm")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "vision_accuracy.json").write_text(json.dumps(results, indent=2))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from symcal.plots import save_figure
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, r in results.items():
        ax.plot(r["offaxis_px"], np.array(r["naive_lateral_mm"]) * 1000, "o", ms=4, label=f"naive, {label}")
        ax.axhline(r["lateral_rms_mm"] * 1000, ls="--", lw=1)
    ax.set_xlabel("sphere centre off axis [px]")
    ax.set_ylabel("lateral error [um]")
    ax.set_title("ellipse-centre bias vs. exact cone estimate (dashed: exact rms)")
    ax.legend(fontsize=7)
    save_figure(fig, out / "vision_bias.png")


if __name__ == "__main__":
    main()
