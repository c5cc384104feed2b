"""Regenerate the physically based sphere images of ``tests/data/pbr/`` (Mitsuba 3, CPU).

A ceramic sphere (rough diffuse with a specular coat: Mitsuba's ``roughplastic``)
on a table, path traced, under several lightings nobody tuned symcal's detector
to: a ring light round the lens, a side light, a textured table, a defocused
lens (a thin lens, not a Gaussian blur), a table as bright as the sphere's rim.
The render is an ideal centred pinhole, three times finer than the camera; every
sub-pixel of the target camera (its own K and distortion, the example camera of
``symcal examples``) is mapped to its undistorted ray with OpenCV and sampled
from the render (bilinear), and each camera pixel is the mean of its sub-pixels.
Sensor noise (2 grey levels) is added before quantisation.

    pip install mitsuba   # or: pip install "symcal[pbr]"
    python tests/data/pbr/render_pbr_set.py [--n 50] [--spp 32] [--seed 0]
    python tests/data/pbr/render_pbr_set.py --centres centres.json --lighting "backlight panel" \
        --out DIR    # the sphere at given centres (studies/closed_loop_pbr.py)

Only a window round the sphere is rendered and stored (``NN_<lighting>.png``, a
few tens of kB); :func:`full_frame` puts it back into the camera's whole frame,
the rest of which is the table's grey with the same sensor noise.
``centres.json`` holds each image's exact sphere centre in the camera frame
[mm], its lighting, its window's offset [px] and the camera.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DIAMETER = 25.4
#: the example camera of ``symcal examples`` (symcal/sim/examples.py)
CAMERA = {"K": [[1600.0, 0, 641.3], [0, 1602.0, 478.6], [0, 0, 1]],
          "dist": [-0.08, 0.05, 0.0006, -0.0004, 0.0], "width": 1280, "height": 960}
#: the render: a centred pinhole, wider than the target so that distortion stays inside,
#: SUPER times finer than the target's pixels (each target pixel is the mean of SUPER^2
#: resampled sub-pixels: a pixel integrates its footprint)
SUPER = 3
F_RENDER, MARGIN = 1600.0 * SUPER, 1.25

LIGHTINGS = {
    # a check of the geometry, not a test of the detector: a self-luminous sphere is a
    # flat disc, which symcal measures to the micrometre
    "uniform light (check)": {"light": "uniform", "table": "none"},
    "ring light, dark table": {"light": "ring", "table": "dark"},
    "ring light, textured table": {"light": "ring", "table": "textured"},
    "side light, dark table": {"light": "side", "table": "dark"},
    "side light, textured table": {"light": "side", "table": "textured"},
    "ring light, defocus": {"light": "ring", "table": "dark", "aperture": 1.2},
    "ring light, bright table (low contrast)": {"light": "ring", "table": "bright"},
    "backlight panel": {"light": "back", "table": "panel"},
}


def _table_texture(rng, size=256):
    """A smooth random grey texture (reflectance 0.15-0.45), as a Mitsuba bitmap."""
    import cv2
    import mitsuba as mi

    t = cv2.GaussianBlur(rng.normal(0, 1, (size, size)), (0, 0), 6)
    t = 0.3 + 0.15 * t / np.abs(t).max() + rng.normal(0, 0.01, (size, size))
    return mi.Bitmap(np.repeat(t[..., None], 3, axis=2).astype(np.float32))


def scene_dict(centre, lighting: dict, rng, spp: int, crop=None) -> dict:
    """The Mitsuba scene of one image (camera frame: x right, y down, z forward, mm)."""
    import mitsuba as mi
    from mitsuba import ScalarTransform4f as T

    W, H = render_size()
    fov = float(np.degrees(2 * np.arctan(W / 2 / F_RENDER)))
    look = T().look_at(origin=[0, 0, 0], target=[0, 0, 1], up=[0, -1, 0])
    if lighting.get("aperture"):
        sensor = {"type": "thinlens", "aperture_radius": lighting["aperture"],
                  "focus_distance": float(centre[2]) + 12.0}
    else:
        sensor = {"type": "perspective"}
    film = {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"},
            "pixel_format": "luminance"}
    if crop is not None:  # (x0, y0, w, h) of the render's film
        film.update(crop_offset_x=crop[0], crop_offset_y=crop[1], crop_width=crop[2],
                    crop_height=crop[3])
    sensor.update({"fov_axis": "x", "fov": fov, "to_world": look, "film": film,
                   "sampler": {"type": "independent", "sample_count": spp,
                               "seed": int(rng.integers(1 << 30))}})
    c = np.asarray(centre, float)
    if lighting["light"] == "uniform":  # a self-luminous sphere: exactly a flat disc
        return {"type": "scene", "integrator": {"type": "path", "max_depth": 1},
                "sensor": sensor,
                "sphere": {"type": "sphere", "center": c.tolist(), "radius": DIAMETER / 2,
                           "emitter": {"type": "area", "radiance": {"type": "rgb",
                                                                   "value": 1.0}}}}
    table_z = c[2] + 30.0 + rng.uniform(0, 30)
    ceramic = {"type": "roughplastic", "distribution": "ggx",
               "alpha": float(rng.uniform(0.08, 0.25)), "int_ior": 1.6,
               "diffuse_reflectance": {"type": "rgb", "value": 0.85}}
    scene = {"type": "scene", "integrator": {"type": "path", "max_depth": 5}, "sensor": sensor,
             "sphere": {"type": "sphere", "center": c.tolist(), "radius": DIAMETER / 2,
                        "bsdf": ceramic}}
    # behind the sphere: a table or a light panel (a rectangle faces +z: turned to the camera)
    back = {"type": "rectangle",
            "to_world": T().translate([c[0], c[1], table_z]).rotate([1, 0, 0], 180).scale(400)}
    if lighting["table"] == "panel":  # a diffuse light panel: the sphere seen against it
        back["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": 1.0}}
        return {**scene, "panel": back}
    if lighting["table"] == "textured":
        back["bsdf"] = {"type": "diffuse", "reflectance": {"type": "bitmap",
                                                           "bitmap": _table_texture(rng)}}
    else:
        grey = {"dark": 0.04, "bright": 0.55}[lighting["table"]]
        back["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": grey}}
    d = {**scene, "table": back,
         "fill": {"type": "constant", "radiance": {"type": "rgb", "value": 0.02}}}
    if lighting["light"] == "ring":
        r_ring = rng.uniform(20, 35)
        for k, a in enumerate(np.linspace(0, 2 * np.pi, 16, endpoint=False)):
            d[f"led{k}"] = {"type": "sphere", "center": [r_ring * np.cos(a), r_ring * np.sin(a), 0.0],
                            "radius": 1.5, "emitter": {"type": "area",
                                                      "radiance": {"type": "rgb", "value": 300.0}}}
    else:
        az = rng.uniform(0, 2 * np.pi)
        pos = c + np.array([180 * np.cos(az), 180 * np.sin(az), -rng.uniform(60, 140)])
        d["side"] = {"type": "rectangle",
                     "to_world": T().look_at(origin=pos.tolist(), target=c.tolist(),
                                             up=[0, 0, 1]).scale(30),
                     "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 30.0}}}
    del mi
    return d


def render_size():
    return int(CAMERA["width"] * MARGIN * SUPER), int(CAMERA["height"] * MARGIN * SUPER)


def _target_to_render(xs, ys):
    """Target-camera pixels -> render pixels (OpenCV's convention: centres at integers)."""
    import cv2

    K, dist = np.array(CAMERA["K"]), np.array(CAMERA["dist"])
    W, H = render_size()
    pts = np.stack([np.ravel(xs), np.ravel(ys)], axis=1).astype(np.float64)[:, None, :]
    und = cv2.undistortPoints(pts, K, dist, criteria=(cv2.TERM_CRITERIA_COUNT
                                                      + cv2.TERM_CRITERIA_EPS, 50, 1e-12))
    und = und.reshape(-1, 2)
    # Mitsuba's pixel centres sit at integer + 0.5 of its film, OpenCV's at integers
    return (F_RENDER * und[:, 0] + W / 2 - 0.5).reshape(np.shape(xs)), \
        (F_RENDER * und[:, 1] + H / 2 - 0.5).reshape(np.shape(xs))


def windows(centre, margin_px: int = 48):
    """The target crop ``(x0, y0, w, h)`` round the sphere's image and the render crop
    that covers it."""
    import cv2

    K, dist = np.array(CAMERA["K"]), np.array(CAMERA["dist"])
    c = np.asarray(centre, float)
    # points of the silhouette cone, projected with the distortion
    z = c / np.linalg.norm(c)
    e1 = np.cross(z, [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(z, e1)
    a = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    rim = c + DIAMETER / 2 * (np.outer(np.cos(a), e1) + np.outer(np.sin(a), e2))
    px, _ = cv2.projectPoints(rim, np.zeros(3), np.zeros(3), K, dist)
    px = px.reshape(-1, 2)
    x0 = int(max(np.floor(px[:, 0].min()) - margin_px, 0))
    y0 = int(max(np.floor(px[:, 1].min()) - margin_px, 0))
    x1 = int(min(np.ceil(px[:, 0].max()) + margin_px, CAMERA["width"]))
    y1 = int(min(np.ceil(px[:, 1].max()) + margin_px, CAMERA["height"]))
    mx, my = _target_to_render(*_subpixels((x0, y0, x1 - x0, y1 - y0)))
    W, H = render_size()
    rx0, ry0 = int(max(np.floor(mx.min()) - 2, 0)), int(max(np.floor(my.min()) - 2, 0))
    rx1, ry1 = int(min(np.ceil(mx.max()) + 3, W)), int(min(np.ceil(my.max()) + 3, H))
    return (x0, y0, x1 - x0, y1 - y0), (rx0, ry0, rx1 - rx0, ry1 - ry0)


def _subpixels(target):
    """Centres of the SUPER x SUPER sub-pixels of every target pixel (OpenCV's convention)."""
    x0, y0, w, h = target
    ys, xs = np.mgrid[0:h * SUPER, 0:w * SUPER].astype(float)
    return x0 + (xs + 0.5) / SUPER - 0.5, y0 + (ys + 0.5) / SUPER - 0.5


def to_camera(render: np.ndarray, target, rcrop) -> np.ndarray:
    """Resample the render crop into the target crop (the target camera's K and distortion):
    bilinear at every sub-pixel, then each pixel the mean of its sub-pixels."""
    import cv2

    x0, y0, w, h = target
    mx, my = _target_to_render(*_subpixels(target))
    sub = cv2.remap(render.astype(np.float32), (mx - rcrop[0]).astype(np.float32),
                    (my - rcrop[1]).astype(np.float32), cv2.INTER_LINEAR)
    return sub.reshape(h, SUPER, w, SUPER).mean(axis=(1, 3))


def full_frame(crop: np.ndarray, offset, seed: int = 0, noise: float = 2.0) -> np.ndarray:
    """The whole image from a stored crop. The rest of the frame is the table far from the
    sphere, which the detector reads only to find candidates: the crop's own border, smoothed
    along itself and carried outward (no seam, no copy of the sphere), with the same sensor
    noise."""
    import cv2

    rng = np.random.default_rng(seed)
    x0, y0 = offset
    h, w = crop.shape
    smooth = cv2.GaussianBlur(crop.astype(np.float32), (0, 0), 4.0)
    pad = ((y0, CAMERA["height"] - y0 - h), (x0, CAMERA["width"] - x0 - w))
    img = np.pad(smooth, pad, mode="edge") + rng.normal(0, noise, (CAMERA["height"],
                                                                   CAMERA["width"]))
    img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    img[y0:y0 + h, x0:x0 + w] = crop
    return img


def slug(lighting: str) -> str:
    return "_".join(re.findall(r"[a-z0-9]+", lighting.lower()))


def random_centre(rng) -> np.ndarray:
    """Stand-off 150-200 mm, the sphere anywhere with its disc inside the middle 80%."""
    z = rng.uniform(150, 200)
    K = np.array(CAMERA["K"])
    u = rng.uniform(0.25, 0.75) * CAMERA["width"]
    v = rng.uniform(0.25, 0.75) * CAMERA["height"]
    return np.array([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z])


def render_one(centre, lighting: str, rng, spp: int):
    """One image of the sphere at `centre` [mm, camera frame] under `lighting`: the uint8
    window round it (exposed so that the diffuse middle is near 200 grey levels, highlights
    clip; sensor noise 2 grey levels) and the window ``(x0, y0, w, h)`` in the camera frame."""
    import mitsuba as mi

    target, rcrop = windows(centre)
    img = np.array(mi.render(mi.load_dict(scene_dict(centre, LIGHTINGS[lighting], rng, spp,
                                                     rcrop))))[..., 0]
    img = to_camera(img, target, rcrop)
    exposure = 200.0 / max(float(np.percentile(img, 99.5)), 1e-6)
    grey = img * exposure + rng.normal(0, 2.0, img.shape)
    return np.clip(np.rint(grey), 0, 255).astype(np.uint8), target


def render_centres(centres, lighting: str, out: Path, spp: int = 16, seed: int = 1):
    """Render the sphere at each of `centres` (e.g. a simulated campaign's, for a closed loop)
    into ``out/<k>.png``, with ``out/windows.json`` listing each window's offset [px]."""
    import cv2

    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k, c in enumerate(np.asarray(centres, float)):
        crop, target = render_one(c, lighting, rng, spp)
        cv2.imwrite(str(out / f"{k}.png"), crop)
        rows.append({"image": f"{k}.png", "centre_mm": c.tolist(),
                     "offset_px": [target[0], target[1]]})
        print(f"{k + 1}/{len(centres)}", flush=True)
    # written once all are rendered (then renamed): an interrupted run leaves no index
    tmp = out / "windows.json.tmp"
    tmp.write_text(json.dumps({"camera": CAMERA, "diameter_mm": DIAMETER, "lighting": lighting,
                               "spp": spp, "seed": seed, "images": rows}, indent=1) + "\n")
    tmp.replace(out / "windows.json")


def main(argv=None):
    import cv2
    import mitsuba as mi

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=56)
    ap.add_argument("--spp", type=int, default=16,
                    help="samples per render pixel (SUPER^2 of them per camera pixel)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(HERE))
    ap.add_argument("--centres", help="a JSON list of sphere centres [mm, camera frame]: render "
                    "those (under --lighting) instead of the test set")
    ap.add_argument("--lighting", default="backlight panel", choices=list(LIGHTINGS))
    args = ap.parse_args(argv)
    mi.set_variant("scalar_rgb")
    out = Path(args.out)
    if args.centres:
        return render_centres(json.loads(Path(args.centres).read_text()), args.lighting, out,
                              args.spp, args.seed)
    rng = np.random.default_rng(args.seed)
    out.mkdir(parents=True, exist_ok=True)
    names, rows = list(LIGHTINGS), []
    for i in range(args.n):
        light = names[i % len(names)]
        centre = random_centre(rng)
        crop, target = render_one(centre, light, rng, args.spp)
        name = f"{i:02d}_{slug(light)}.png"
        cv2.imwrite(str(out / name), crop)
        rows.append({"image": name, "lighting": light, "centre_mm": centre.tolist(),
                     "offset_px": [target[0], target[1]]})
        print(f"{name}: {light}, centre {np.round(centre, 3).tolist()}", flush=True)
    (out / "centres.json").write_text(json.dumps(
        {"camera": CAMERA, "diameter_mm": DIAMETER, "spp": args.spp, "seed": args.seed,
         "renderer": f"mitsuba {mi.__version__} scalar_rgb", "images": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
