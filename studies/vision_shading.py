"""Vision on shaded, blurred and textured spheres: what comes back `ok`, how wrong, and how
well the predicted std says so.

The shaded analytic renderer (ambient + Lambert + Blinn-Phong, coaxial or side light,
dark or textured table, blur), 2048 x 1536 with distortion, f = 2500 px, D = 25.4 mm,
stand-off 150-200 mm, up to 40% of the half-width off axis, noise 2 grey levels.
For each lighting: the images measured `ok`, their lateral and depth errors, the median
predicted std, and the worst lateral error in units of its own predicted lateral std.

    MPLBACKEND=Agg python studies/vision_shading.py [--images 10] [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

from _common import parse

from symcal.vision.camera import Camera
from symcal.vision.detect import measure_sphere
from symcal.vision.render import render_sphere

D = 25.4
DIST = (-0.08, 0.04, 0.0008, -0.0006)
SIDE = (0.7, 0.2, -0.7)
LIGHTINGS = {
    "flat disc": {},
    "flat disc, 2 px blur": {"blur_sigma": 2.0},
    "coaxial light, dark table": {"shading": {"light": "coaxial", "ambient": 0.1, "diffuse": 0.9},
                                  "background": 20},
    "coaxial light + highlight": {"shading": {"light": "coaxial", "ambient": 0.3, "diffuse": 0.5,
                                              "specular": 0.6, "shininess": 60}, "background": 20},
    "coaxial, 1 px blur": {"shading": {"light": "coaxial", "ambient": 0.3, "diffuse": 0.7},
                           "background": 20, "blur_sigma": 1.0},
    "soft shading 5%, coaxial": {"shading": {"light": "coaxial", "ambient": 0.95, "diffuse": 0.05},
                                 "background": 30},
    "soft shading 10%, coaxial": {"shading": {"light": "coaxial", "ambient": 0.9, "diffuse": 0.1},
                                  "background": 30},
    "soft shading 20%, side light": {"shading": {"light": SIDE, "ambient": 0.8, "diffuse": 0.2},
                                     "background": 30},
    "hard side light": {"shading": {"light": SIDE, "ambient": 0.25, "diffuse": 0.75},
                        "background": 25},
    "hard side light, textured table": {"shading": {"light": SIDE, "ambient": 0.25,
                                                    "diffuse": 0.75},
                                        "background": 60, "texture": 6},
    "heavy blur (5 px)": {"blur_sigma": 5.0},
}


def field_positions(rng, n):
    z = rng.uniform(150, 200, n)
    off = rng.uniform(0, 0.4, n) * 1024 / 2500 * z
    ang = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([off * np.cos(ang), 0.75 * off * np.sin(ang), z])


def _row(name, ms, centres):
    ok = [(m, c) for m, c in zip(ms, centres) if m.ok]
    row = {"lighting": name, "images": len(ms), "ok": len(ok),
           "statuses": dict(Counter(m.status for m in ms))}
    if ok:
        e = np.array([(m.xyz - c) * 1000 for m, c in ok])
        s = np.array([m.std_xyz * 1000 for m, _ in ok])
        lat, dz = np.hypot(e[:, 0], e[:, 1]), np.abs(e[:, 2])
        s_lat = np.hypot(s[:, 0], s[:, 1])
        row.update({"lateral_um": [float(np.median(lat)), float(lat.max())],
                    "depth_um": [float(np.median(dz)), float(dz.max())],
                    "std_lateral_um": float(np.median(s_lat)), "std_depth_um": float(np.median(s[:, 2])),
                    "worst_lateral_in_std": float(np.max(lat / s_lat))})
    return row


def render_table(rows) -> str:
    """The Markdown table of the rows (also used by ``paper_readme``)."""
    lines = ["| lighting | `ok` | lateral error median / worst [µm] | depth error median / worst "
             "[µm] | predicted std lateral / depth [µm] | worst lateral error / its std | "
             "other statuses |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        other = ", ".join(f"{k} {v}" for k, v in r["statuses"].items() if k != "ok") or "–"
        if r["ok"]:
            lines.append(f"| {r['lighting']} | {r['ok']}/{r['images']} | "
                         f"{r['lateral_um'][0]:.1f} / {r['lateral_um'][1]:.1f} | "
                         f"{r['depth_um'][0]:.0f} / {r['depth_um'][1]:.0f} | "
                         f"{r['std_lateral_um']:.1f} / {r['std_depth_um']:.0f} | "
                         f"{r['worst_lateral_in_std']:.1f} | {other} |")
        else:
            lines.append(f"| {r['lighting']} | 0/{r['images']} | – | – | – | – | {other} |")
    return "\n".join(lines)


def main(argv=None):
    args = parse(__doc__, argv, images=(int, 10, "images per lighting"))
    from tqdm import tqdm

    cam = Camera.ideal(dist=DIST)
    rows = []
    for name, kw in LIGHTINGS.items():
        rng = np.random.default_rng(args.seed)
        centres = field_positions(rng, args.images)
        ms = [measure_sphere(render_sphere(cam, c, D, noise_sigma=2.0, rng=rng, **kw), cam, D)
              for c in tqdm(centres, desc=name, leave=False)]
        rows.append(_row(name, ms, centres))
    table = render_table(rows)
    print(table)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "vision_shading.json").write_text(json.dumps({"rows": rows, "images": args.images,
                                                         "seed": args.seed}, indent=1))
    (out / "vision_shading.md").write_text(table + "\n")
    print(f"wrote {out / 'vision_shading.md'} and .json")


if __name__ == "__main__":
    main()
