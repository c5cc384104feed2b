"""An exact synthetic renderer of a sphere's perspective silhouette.

Written independently of the detector (numpy only, its own inverse
distortion): it is the ground truth the detector is tested against. Every
pixel is supersampled on an ``s x s`` grid in *distorted* image coordinates;
each sample is mapped to its undistorted ray, which either meets the sphere
(``(r . c)^2 >= |r|^2 (|c|^2 - R^2)``) or not. Only pixels near the
silhouette are supersampled; the others are decided at their centre.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera

__all__ = ["render_sphere", "undistort_normalized", "distort_normalized"]


def distort_normalized(x, y, dist):
    """OpenCV's distortion model (k1, k2, p1, p2, k3) on normalized coordinates."""
    d = np.zeros(5)
    d[: min(5, len(dist))] = np.asarray(dist, float)[:5]
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


def undistort_normalized(xd, yd, dist, iterations: int = 30):
    """Invert :func:`distort_normalized` by Newton's method (independent of OpenCV)."""
    if not np.any(np.asarray(dist)[:5]):
        return xd.copy(), yd.copy()
    x, y = xd.copy(), yd.copy()
    h = 1e-7
    for _ in range(iterations):
        fx, fy = distort_normalized(x, y, dist)
        ex, ey = fx - xd, fy - yd
        ax, ay = distort_normalized(x + h, y, dist)
        bx, by = distort_normalized(x, y + h, dist)
        j11, j21 = (ax - fx) / h, (ay - fy) / h
        j12, j22 = (bx - fx) / h, (by - fy) / h
        det = j11 * j22 - j12 * j21
        x -= (j22 * ex - j12 * ey) / det
        y -= (-j21 * ex + j11 * ey) / det
        if max(np.max(np.abs(ex)), np.max(np.abs(ey))) < 1e-15:
            break
    return x, y


def _inside(u, v, camera: Camera, c, R):
    K = camera.K
    yn = (v - K[1, 2]) / K[1, 1]
    xn = (u - K[0, 2] - K[0, 1] * yn) / K[0, 0]
    xu, yu = undistort_normalized(xn, yn, camera.dist)
    dot = xu * c[0] + yu * c[1] + c[2]
    n2 = xu * xu + yu * yu + 1.0
    return (dot > 0) & (dot * dot >= n2 * (c @ c - R * R))


def _shade(u, v, camera: Camera, c, R, fg, bg, shading):
    """Sample values at (u, v): the shaded sphere where the ray meets it, `bg` elsewhere.

    ``shading``: ``ambient`` and ``diffuse`` fractions of `fg` (Lambert), a
    ``light`` direction in the camera frame pointing from the scene to the
    light (``"coaxial"``: a ring light around the lens, i.e. towards the
    camera), and a Blinn-Phong highlight ``specular`` (a fraction of 255 - fg)
    with exponent ``shininess``.
    """
    K = camera.K
    yn = (v - K[1, 2]) / K[1, 1]
    xn = (u - K[0, 2] - K[0, 1] * yn) / K[0, 0]
    xu, yu = undistort_normalized(xn, yn, camera.dist)
    d = np.stack([xu, yu, np.ones_like(xu)], -1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    dc = d @ c
    disc = dc * dc - (c @ c - R * R)
    hit = (dc > 0) & (disc >= 0)
    t = dc - np.sqrt(np.clip(disc, 0, None))
    n = (t[..., None] * d - c) / R
    view = -d
    light = shading.get("light", "coaxial")
    L = view if isinstance(light, str) else np.broadcast_to(
        np.asarray(light, float) / np.linalg.norm(light), d.shape)
    lam = np.clip(np.sum(n * L, -1), 0, None)
    val = fg * (shading.get("ambient", 0.15) + shading.get("diffuse", 0.85) * lam)
    ks = shading.get("specular", 0.0)
    if ks:
        h = L + view
        h /= np.linalg.norm(h, axis=-1, keepdims=True)
        val = val + ks * (255.0 - fg) * np.clip(np.sum(n * h, -1), 0, None) ** shading.get(
            "shininess", 40.0)
    return np.where(hit, val, bg)


def _draw_sphere(img, camera, c, R, fg, bg, shading, s):
    """The sphere drawn into `img` in place, supersampled on the edge.

    Returns ``(v0, v1, u0, u1, inside, edge)`` of the region drawn, or None
    when the sphere is not in the image.
    """
    H, W = img.shape
    # Region of interest: the silhouette's bounding box from a coarse grid, padded.
    step = 8
    vv, uu = np.mgrid[0:H:step, 0:W:step].astype(float)
    coarse = _inside(uu, vv, camera, c, R)
    if not coarse.any():
        return None
    rows, cols = np.nonzero(coarse)
    v0, v1 = max(rows.min() * step - 2 * step, 0), min(rows.max() * step + 2 * step, H - 1)
    u0, u1 = max(cols.min() * step - 2 * step, 0), min(cols.max() * step + 2 * step, W - 1)
    v, u = np.mgrid[v0:v1 + 1, u0:u1 + 1].astype(float)
    centre_in = _inside(u, v, camera, c, R)
    cover = centre_in.astype(float)
    # Pixels whose 3x3 neighbourhood is mixed lie on the edge: supersample them.
    pad = np.pad(centre_in, 1, mode="edge")
    mixed = np.zeros_like(centre_in)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            mixed |= pad[1 + dv:1 + dv + centre_in.shape[0], 1 + du:1 + du + centre_in.shape[1]] != centre_in
    ev, eu = np.nonzero(mixed)
    offs = (np.arange(s) + 0.5) / s - 0.5
    ou, ov = np.meshgrid(offs, offs)
    su = u[ev, eu][:, None] + ou.ravel()[None, :]
    sv = v[ev, eu][:, None] + ov.ravel()[None, :]
    if shading is None:
        cover[ev, eu] = _inside(su, sv, camera, c, R).mean(axis=1)
        img[v0:v1 + 1, u0:u1 + 1] = bg + (fg - bg) * cover
    else:
        roi = np.where(centre_in, _shade(u, v, camera, c, R, fg, bg, shading), bg)
        roi[ev, eu] = _shade(su, sv, camera, c, R, fg, bg, shading).mean(axis=1)
        img[v0:v1 + 1, u0:u1 + 1] = roi
    return v0, v1, u0, u1, centre_in, mixed


def _add_clutter(img, camera, c, R, fg):
    """A bar and a few small dots far from the sphere, in place."""
    H, W = img.shape
    rng_c = np.random.default_rng(12345)
    img[20:40, 20:W // 4] = fg  # a bar along the top-left border region
    for _ in range(5):
        cu, cv_ = rng_c.integers(40, W - 40), rng_c.integers(40, H - 40)
        if np.hypot(cu - camera.K[0, 2] - camera.f * c[0] / c[2],
                    cv_ - camera.K[1, 2] - camera.f * c[1] / c[2]) > camera.f * R / c[2] + 60:
            img[cv_ - 4:cv_ + 4, cu - 4:cu + 4] = fg


def _add_texture(img, texture, bg, shading, roi):
    """A smooth random texture of amplitude `texture` on the background (a table)."""
    from scipy.ndimage import gaussian_filter

    H, W = img.shape
    rng_t = np.random.default_rng(777)
    field = gaussian_filter(rng_t.normal(size=(H, W)), 4.0)
    field *= texture / max(float(np.std(field)), 1e-12)
    if shading is None:
        outside = np.isclose(img, bg)
    else:
        outside = np.ones((H, W), bool)
        if roi is not None:
            v0, v1, u0, u1, centre_in, mixed = roi
            outside[v0:v1 + 1, u0:u1 + 1] = ~centre_in & ~mixed
    return img + np.where(outside, field, 0.0)


def render_sphere(camera: Camera, centre_mm, diameter_mm: float, *, bright: bool = True,
                  foreground: float = 200.0, background: float = 30.0, noise_sigma: float = 0.0,
                  blur_sigma: float = 0.0, supersample: int = 8, rng=None,
                  clutter: bool = False, shading: dict | None = None,
                  texture: float = 0.0) -> np.ndarray:
    """The 8-bit image of a sphere seen by `camera`.

    Parameters
    ----------
    camera : Camera
    centre_mm : array_like, shape (3,), [mm]
        Sphere centre in the camera frame (z > 0 in front).
    diameter_mm : float, [mm]
    bright : bool
        A bright sphere on a dark background (default) or the reverse.
    foreground, background : float, [grey levels]
        Sphere and background levels (swapped when ``bright`` is False).
    noise_sigma : float, [grey levels]
        Gaussian noise added after rendering.
    blur_sigma : float, [px]
        Optional Gaussian blur (optics) before the noise.
    supersample : int
        Samples per pixel side near the edge.
    clutter : bool
        Add a few distracting shapes (a bar and small dots) far from the sphere.
    shading : dict, optional
        Shade the sphere instead of a flat disc (see :func:`_shade`): Lambert
        with ambient, a coaxial or directional light, an optional highlight.
    texture : float, [grey levels]
        Amplitude of a smooth random texture on the background (a table).

    Returns
    -------
    image : ndarray of uint8, shape (height, width)
    """
    c = np.asarray(centre_mm, dtype=float)
    R = 0.5 * float(diameter_mm)
    H, W = camera.height, camera.width
    fg, bg = (foreground, background) if bright else (background, foreground)
    img = np.full((H, W), bg, dtype=float)
    roi = _draw_sphere(img, camera, c, R, fg, bg, shading, int(supersample))
    if clutter:
        _add_clutter(img, camera, c, R, fg)
    if texture:
        img = _add_texture(img, texture, bg, shading, roi)
    if blur_sigma > 0:
        from scipy.ndimage import gaussian_filter
        img = gaussian_filter(img, blur_sigma)
    if noise_sigma > 0:
        rng = np.random.default_rng() if rng is None else rng
        img = img + rng.normal(0.0, noise_sigma, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
