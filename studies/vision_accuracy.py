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
        err, naive, offaxis, zs = [], [], [], []
        for k, c in enumerate(tqdm(C, desc=label, unit="image", leave=False)):
            m = measure_sphere(render_sphere(cam, c, D, bright=bool(k % 2), noise_sigma=2.0,
                                             rng=rng), cam, D)
            if not m.ok:
                raise SystemExit(f"{label}: image {k}: {m.status}")
            err.append(m.xyz - c)
            naive.append(m.naive_xyz - c)
            offaxis.append(np.hypot(c[0], c[1]) / c[2] * cam.f)
            zs.append(c[2])
        err, naive = np.array(err), np.array(naive)
        rms = lambda e: (float(np.sqrt(np.mean(e[:, :2] ** 2))), float(np.sqrt(np.mean(e[:, 2] ** 2))))
        results[label] = {"lateral_rms_mm": rms(err)[0], "z_rms_mm": rms(err)[1],
                          "naive_lateral_rms_mm": rms(naive)[0], "naive_z_rms_mm": rms(naive)[1],
                          "offaxis_px": offaxis, "standoff_mm": zs,
                          "naive_lateral_mm": np.hypot(naive[:, 0], naive[:, 1]).tolist(),
                          "exact_lateral_mm": np.hypot(err[:, 0], err[:, 1]).tolist()}
        print(f"{label}: {n} images: exact lateral rms {rms(err)[0]:.5f} mm (<= 0.005), z rms "
              f"{rms(err)[1]:.4f} mm (<= 0.05); naive ellipse centre: lateral rms {rms(naive)[0]:.4f} mm, "
              f"z rms {rms(naive)[1]:.3f} mm")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "vision_accuracy.json").write_text(json.dumps(results, indent=2))
    _figures(results, out, rng)


def _figures(results, out, rng):
    """Fig. 6 (one rendered image: the fitted edge, the exact and the naive centre) and the bias."""
    from _common import pyplot
    from symcal.plots import save_figure

    plt = pyplot()
    # -- Fig. 6: one off-axis image ---------------------------------------------------------
    cam = Camera.ideal()
    c = np.array([40.0, 25.0, 150.0])
    img = render_sphere(cam, c, D, bright=True, noise_sigma=2.0, rng=rng)
    m = measure_sphere(img, cam, D)
    if not m.ok:
        raise SystemExit(f"Fig. 6 image: {m.status}")
    K = cam.K
    proj = lambda p: (K[:2, :2] @ (p[:2] / p[2]) + K[:2, 2])
    true_px, exact_px = proj(c), proj(m.xyz)
    naive_px = np.array(m.ellipse["centre_px"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
    r = 1.3 * m.ellipse["axes_px"][0]
    x0, y0 = true_px
    a1.imshow(img, cmap="gray", origin="upper")
    A, B, C, Dc, E, F = m.ellipse["conic_normalized"]
    gx, gy = np.meshgrid(np.linspace(x0 - r, x0 + r, 400), np.linspace(y0 - r, y0 + r, 400))
    u, v = (gx - K[0, 2]) / K[0, 0], (gy - K[1, 2]) / K[1, 1]
    a1.contour(gx, gy, A * u * u + B * u * v + C * v * v + Dc * u + E * v + F, [0],
               colors="C1", linewidths=1)
    a1.plot([], [], color="C1", label="fitted edge (conic)")
    a1.set_xlim(x0 - r, x0 + r)
    a1.set_ylim(y0 + r, y0 - r)
    a1.set_xlabel("u [px]")
    a1.set_ylabel("v [px]")
    a1.set_title(f"rendered sphere, D = {D} mm at ({c[0]:g}, {c[1]:g}, {c[2]:g}) mm", fontsize=10)
    a1.legend(fontsize=8, loc="upper left")
    for p, style, lab in ((true_px, "k+", "true centre"), (exact_px, "C0x", "exact (cone)"),
                          (naive_px, "C3o", "naive (ellipse centre)")):
        a2.plot(*p, style, ms=12, mew=2, mfc="none", label=lab)
    h = 1.4 * max(np.abs(naive_px - true_px).max(), 0.5)
    a2.set_xlim(x0 - h, x0 + h)
    a2.set_ylim(y0 + h, y0 - h)
    a2.set_aspect("equal")
    a2.set_xlabel("u [px]")
    a2.set_ylabel("v [px]")
    d_naive = np.linalg.norm(naive_px - true_px)
    d_exact = np.linalg.norm(exact_px - true_px)
    e_naive = np.linalg.norm(m.naive_xyz - c) * 1e3
    e_exact = np.linalg.norm(m.xyz - c) * 1e3
    a2.set_title(f"zoom: the ellipse centre is {d_naive:.1f} px off (3D error {e_naive:.0f} µm);\n"
                 f"the exact centre {d_exact:.3f} px (3D error {e_exact:.1f} µm)", fontsize=10)
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=8)
    fig.suptitle("Fig. 6: the edge fit and the sphere centre", fontsize=11)
    fig.tight_layout()
    save_figure(fig, out / "fig06_edge_fit.png")
    plt.close(fig)
    # -- the bias across the field ---------------------------------------------------------
    fig, axes = plt.subplots(1, len(results), figsize=(6 * len(results), 4.5), sharey=True)
    for ax, (label, r) in zip(np.atleast_1d(axes), results.items()):
        sc = ax.scatter(r["offaxis_px"], np.array(r["naive_lateral_mm"]) * 1e3,
                        c=r["standoff_mm"], cmap="viridis", s=18, marker="o",
                        label="naive ellipse centre")
        ax.scatter(r["offaxis_px"], np.maximum(np.array(r["exact_lateral_mm"]) * 1e3, 1e-3),
                   c=r["standoff_mm"], cmap="viridis", s=18, marker="x", label="exact (cone)")
        ax.set_yscale("log")
        ax.set_xlabel("sphere centre off the optical axis [px]")
        ax.set_title(f"lens: {label}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    np.atleast_1d(axes)[0].set_ylabel("lateral error of the centre [µm]")
    fig.colorbar(sc, ax=axes, label="stand-off [mm]")
    fig.suptitle("centre error across the field (2048 x 1536 px, f = 2500 px, noise 2 grey levels)",
                 fontsize=11)
    save_figure(fig, out / "vision_bias.png")
    plt.close(fig)


if __name__ == "__main__":
    main()
