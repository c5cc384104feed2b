"""Vision throughput and accuracy: symcal's detector against a plain OpenCV pipeline.

Images are rendered first (not timed), kept in memory and also written as PNG
files. Timed: ``measure_sphere`` per image, in memory and from file. Baseline
in the same run: Otsu threshold, the largest external contour and
``cv2.fitEllipse`` with the ellipse centre back-projected (the usual
"fit an ellipse to the blob" approach). Rates are medians over the images.

Shaded spheres (coaxial light with a highlight, the analytic renderer): the limb
model that symcal chooses for them, against the flat-disc edge model forced on
the same images (fast, and biased by the shading), in the same run.

    python benchmarks/vision_speed.py [--images 10]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import cv2
import numpy as np

from symcal.vision.camera import Camera
from symcal.vision.detect import DetectSettings, measure_sphere
from symcal.vision.measure import _read
from symcal.vision.render import render_sphere

D = 25.4


def baseline(img, cam):
    _, bw = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    contours, _ = cv2.findContours(bw, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cnt = max(contours, key=cv2.contourArea)
    (u, v), (a, b), _ = cv2.fitEllipse(cnt)
    x = (u - cam.K[0, 2]) / cam.K[0, 0]
    y = (v - cam.K[1, 2]) / cam.K[1, 1]
    r = 0.5 * min(a, b) / cam.f
    d = 0.5 * D / np.sin(np.arctan(r))
    ray = np.array([x, y, 1.0])
    return d * ray / np.linalg.norm(ray)


def positions(cam, n, rng):
    """`n` sphere centres at 150-200 mm, up to 40% of the half-width off axis [mm]."""
    z = rng.uniform(150, 200, n)
    off = rng.uniform(0, 0.4, n) * (cam.width / 2) / cam.f * z
    ang = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([off * np.cos(ang), 0.75 * off * np.sin(ang), z])


def run(cam, n, rng, tmp):
    C = positions(cam, n, rng)
    imgs = [render_sphere(cam, c, D, noise_sigma=2.0, rng=rng) for c in C]
    paths = []
    for k, im in enumerate(imgs):
        p = os.path.join(tmp, f"{cam.width}_{k}.png")
        cv2.imwrite(p, im)
        paths.append(p)
    t_mem, t_file, t_base, err, err_b = [], [], [], [], []
    for im, p, c in zip(imgs, paths, C):
        t0 = time.perf_counter()
        m = measure_sphere(im, cam, D)
        t_mem.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        measure_sphere(_read(p), cam, D)
        t_file.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        xb = baseline(im, cam)
        t_base.append(time.perf_counter() - t0)
        err.append(m.xyz - c)
        err_b.append(xb - c)
    err, err_b = np.array(err), np.array(err_b)
    rms = lambda e: (np.sqrt(np.mean(e[:, :2] ** 2)), np.sqrt(np.mean(e[:, 2] ** 2)))
    return {"mem": 1 / statistics.median(t_mem), "file": 1 / statistics.median(t_file),
            "base": 1 / statistics.median(t_base), "rms": rms(err), "rms_base": rms(err_b)}


SHADED = {"light": "coaxial", "ambient": 0.3, "diffuse": 0.5, "specular": 0.6, "shininess": 60}


def run_shaded(cam, n, rng):
    """Limb model (symcal's choice) against the flat-disc model forced, on shaded spheres."""
    C = positions(cam, n, rng)
    imgs = [render_sphere(cam, c, D, noise_sigma=2.0, rng=rng, shading=SHADED) for c in C]
    flat = DetectSettings(max_shading=np.inf)
    out = {}
    for key, st in (("limb", None), ("flat", flat)):
        t, err, ok = [], [], 0
        for im, c in zip(imgs, C):
            t0 = time.perf_counter()
            m = measure_sphere(im, cam, D, st)
            t.append(time.perf_counter() - t0)
            if m.ok:
                ok += 1
                err.append(m.xyz - c)
        e = np.array(err) if err else np.full((1, 3), np.nan)
        out[key] = (1 / statistics.median(t), ok, float(np.sqrt(np.mean(e[:, :2] ** 2))),
                    float(np.sqrt(np.mean(e[:, 2] ** 2))))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--images", type=int, default=10)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        for label, cam in (("2048x1536, f 2500 px", Camera.ideal(2500, 2048, 1536)),
                           ("3384x2704 (the paper's GT3400), f 4130 px",
                            Camera.ideal(4130, 3384, 2704))):
            r = run(cam, args.images, rng, tmp)
            print(f"{label}: symcal {r['mem']:.1f} images/s in memory, {r['file']:.1f} images/s "
                  f"from PNG; lateral rms {r['rms'][0]:.5f} mm, z rms {r['rms'][1]:.4f} mm")
            print(f"    baseline threshold + cv2.fitEllipse: {r['base']:.1f} images/s; lateral rms "
                  f"{r['rms_base'][0]:.4f} mm, z rms {r['rms_base'][1]:.3f} mm")
            print(f"    ratio symcal / baseline speed: {r['mem'] / r['base']:.2f}x; "
                  f"accuracy gain lateral {r['rms_base'][0] / r['rms'][0]:.0f}x, "
                  f"z {r['rms_base'][1] / r['rms'][1]:.0f}x")
        cam = Camera.ideal(2500, 2048, 1536)
        r = run_shaded(cam, args.images, rng)
        for key, label in (("limb", "limb model (symcal's choice)"),
                           ("flat", "flat-disc model forced")):
            rate, ok, lat, dz = r[key]
            print(f"shaded sphere 2048x1536, {label}: {rate:.1f} images/s, {ok}/{args.images} ok, "
                  f"lateral rms {lat:.4f} mm, z rms {dz:.4f} mm")
        print(f"    ratio limb / flat speed: {r['limb'][0] / r['flat'][0]:.2f}x")


if __name__ == "__main__":
    main()
