"""Sphere detection and its exact 3D centre from the silhouette cone.

Pipeline for one image:

1. **Blob**: Otsu threshold on a downsampled copy, connected components,
   the candidate chosen by size, contrast and circularity. Both polarities
   (bright sphere on dark, dark on bright) are tried.
2. **Edges**: radial intensity profiles from the coarse centre, sampled at
   full resolution with bilinear interpolation; on each, the half-level
   crossing, refined by the first-moment (area) estimator around it.
3. **Undistortion** of the edge points with the camera's distortion
   (``cv2.undistortPoints``) into normalized image coordinates.
4. **Robust conic**: an algebraic conic fit, refined by rejecting points whose
   Sampson distance exceeds 3.5 robust standard deviations, repeated.
5. **Centre**: the conic is the cone of rays tangent to the sphere,
   ``Q ~ c c^T - (|c|^2 - R^2) I``. Its eigenvector with the eigenvalue of
   the odd sign is the direction of the centre ``c``; the ratio of the
   eigenvalues gives ``|c|^2 = R^2 (1 - lambda_double / lambda_single)``.
   This is exact under perspective, off axis too.

The *naive* estimate reported beside it back-projects the centre of the
fitted ellipse, at the distance given by its semi-minor axis: off the optical
axis the ellipse centre is not the image of the sphere centre, and the naive
estimate shows that bias.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .camera import Camera

__all__ = ["Measurement", "DetectSettings", "measure_sphere", "centre_from_conic",
           "fit_conic_robust", "naive_centre"]


@dataclass(frozen=True)
class DetectSettings:
    """Detection settings.

    Attributes
    ----------
    n_rays : int
        Radial profiles (edge points) around the silhouette.
    z_range : tuple of float, [mm]
        Plausible stand-offs; a blob whose apparent size implies a distance
        outside is rejected as "wrong apparent size".
    min_contrast : float, [grey levels]
    min_circularity : float
        ``4 pi area / perimeter^2`` of the coarse blob (1 for a disc).
    saturation_fraction : float
        Reject when more than this fraction of the sphere's pixels is at 0 or 255.
    border_margin : float, [px]
        The silhouette must stay this far inside the image.
    max_shading : float
        Largest change of the disc's grey level between its rim and half-way to
        its centre (the mean over a sector of rays, the worst of 16 sectors),
        as a fraction of the rim contrast, that the flat-disc edge model
        accepts. A flat disc shows well under 1%. Under shading the half-level
        edge moves inward while the conic still fits it perfectly: on the
        shaded renderer of the tests 5% of shading costs up to 55 um in depth,
        10% up to 100 um, 20% 250 um (coaxial light). Above the limit the
        status is ``shaded sphere``, never a confidently wrong ``ok``.
        Above the limit the silhouette is placed by a limb model instead
        (:func:`_shaded_edge_points`).
    max_half_rim_spread_px : float, [px]
        With the limb model, the centres fitted to opposite half rims must
        agree to this, in image pixels (a correct silhouette gives one centre;
        a terminator or a side light biases one side). Otherwise the status
        is ``shaded sphere``.
    """

    n_rays: int = 2880
    z_range: tuple = (30.0, 2000.0)
    min_contrast: float = 20.0
    min_circularity: float = 0.75
    saturation_fraction: float = 0.2
    border_margin: float = 3.0
    max_shading: float = 0.04
    max_half_rim_spread_px: float = 1.0


@dataclass(frozen=True)
class Measurement:
    """The sphere seen in one image.

    Attributes
    ----------
    status : str
        ``"ok"`` or what went wrong (``"no sphere"``, ``"cut by border"``, ...).
    xyz : ndarray, shape (3,), [mm]
        Sphere centre in the camera frame (NaN unless ok).
    naive_xyz : ndarray, shape (3,), [mm]
        The ellipse-centre estimate (biased off axis).
    edge_rms_px : float
        RMS distance of the kept edge points to the fitted conic [px].
    n_edge : int
        Edge points kept by the robust fit.
    ellipse : dict
        Centre, axes [px] of the fitted silhouette and its conic in normalized
        image coordinates (``A x^2 + B xy + C y^2 + D x + E y + F = 0``), for plots.
    """

    status: str
    xyz: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    naive_xyz: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    edge_rms_px: float = float("nan")
    n_edge: int = 0
    ellipse: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


# -- geometry -------------------------------------------------------------------------
def _conic_matrix(a):
    A, B, C, D, E, F = a
    return np.array([[A, B / 2, D / 2], [B / 2, C, E / 2], [D / 2, E / 2, F]])


def _sampson(a, x, y):
    A, B, C, D, E, F = a
    val = A * x * x + B * x * y + C * y * y + D * x + E * y + F
    gx, gy = 2 * A * x + B * y + D, B * x + 2 * C * y + E
    return val / np.sqrt(gx * gx + gy * gy + 1e-300)


def _fit_conic(x, y):
    # Normalise for conditioning, then the smallest right singular vector.
    mx, my = x.mean(), y.mean()
    s = np.sqrt(np.mean((x - mx) ** 2 + (y - my) ** 2)) + 1e-300
    u, v = (x - mx) / s, (y - my) / s
    M = np.column_stack([u * u, u * v, v * v, u, v, np.ones_like(u)])
    a = np.linalg.eigh(M.T @ M)[1][:, 0]  # smallest right singular vector of M
    # Undo the normalisation: substitute u = (x - mx)/s, v = (y - my)/s.
    T = np.array([[1 / s, 0, -mx / s], [0, 1 / s, -my / s], [0, 0, 1.0]])
    Q = T.T @ _conic_matrix(a) @ T
    return np.array([Q[0, 0], 2 * Q[0, 1], Q[1, 1], 2 * Q[0, 2], 2 * Q[1, 2], Q[2, 2]])


def fit_conic_robust(x, y, rounds: int = 4, k: float = 3.5):
    """Conic through points, rejecting outliers by their Sampson distance.

    Returns
    -------
    a : ndarray, shape (6,)
        ``A x^2 + B xy + C y^2 + D x + E y + F = 0``.
    keep : ndarray of bool
    """
    keep = np.ones(len(x), bool)
    a = _fit_conic(x, y)
    for _ in range(rounds):
        d = np.abs(_sampson(a, x, y))
        scale = 1.4826 * np.median(d[keep]) + 1e-15
        new = d <= k * scale
        if new.sum() < 6:
            break
        if np.array_equal(new, keep):
            break
        keep = new
        a = _fit_conic(x[keep], y[keep])
    return a, keep


def centre_from_conic(a, radius_mm: float):
    """Sphere centre [mm] from its silhouette conic in normalized coordinates.

    Parameters
    ----------
    a : array_like, shape (6,)
        Conic ``A x^2 + B xy + C y^2 + D x + E y + F = 0`` in normalized
        (undistorted, ``K^-1``) image coordinates.
    radius_mm : float

    Returns
    -------
    c : ndarray, shape (3,), or None when the conic is not a sphere's cone.
    """
    Q = _conic_matrix(np.asarray(a, float))
    w, V = np.linalg.eigh(Q)
    signs = np.sign(w)
    if abs(signs.sum()) != 1 or np.any(signs == 0):
        return None  # not a real ellipse cone
    odd = int(np.flatnonzero(signs != np.sign(signs.sum()))[0])
    others = [i for i in range(3) if i != odd]
    lam1, lam2 = w[odd], np.mean(w[others])
    ratio = 1.0 - lam2 / lam1
    if ratio <= 1.0:
        return None
    d = radius_mm * np.sqrt(ratio)
    e = V[:, odd]
    if e[2] < 0:
        e = -e
    return d * e


def _ellipse_params(a):
    """Centre and semi-axes of a conic (normalized units)."""
    A, B, C, D, E, F = a
    M = np.array([[A, B / 2], [B / 2, C]])
    centre = np.linalg.solve(M, -0.5 * np.array([D, E]))
    Fc = F + 0.5 * (D * centre[0] + E * centre[1])
    w = np.linalg.eigvalsh(M)
    axes = np.sqrt(np.abs(-Fc / w))
    return centre, np.sort(axes)[::-1]


def naive_centre(a, radius_mm: float):
    """The ellipse-centre estimate: the back-projected centre at the distance of the
    semi-minor axis (as if the sphere were on the optical axis)."""
    centre, axes = _ellipse_params(a)
    alpha = np.arctan(axes[1])  # half-angle of the cone if it were on axis
    d = radius_mm / np.sin(alpha)
    ray = np.array([centre[0], centre[1], 1.0])
    return d * ray / np.linalg.norm(ray), centre, axes


# -- image processing -----------------------------------------------------------------
def _candidates(img, camera: Camera, radius_mm, settings: DetectSettings):
    import cv2

    H, W = img.shape
    scale = max(1, int(np.ceil(max(H, W) / 640)))
    small = cv2.resize(img, (W // scale, H // scale), interpolation=cv2.INTER_AREA)
    t, _ = cv2.threshold(small, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    f = camera.f
    r_min = f * radius_mm / settings.z_range[1] / scale
    r_max = f * radius_mm / settings.z_range[0] / scale
    out = []
    for polarity, mask in (("bright", small > t), ("dark", small <= t)):
        n, labels, stats, cents = cv2.connectedComponentsWithStats(mask.astype(np.uint8), 8)
        for i in range(1, n):
            x0, y0, w, h, area = stats[i]
            if area < 20:
                continue
            r_eq = np.sqrt(area / np.pi)
            comp = (labels[y0:y0 + h, x0:x0 + w] == i).astype(np.uint8)
            contours, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            perim = max(cv2.arcLength(contours[0], True), 1.0)
            circ = 4 * np.pi * area / perim ** 2
            touches = x0 <= 0 or y0 <= 0 or x0 + w >= small.shape[1] or y0 + h >= small.shape[0]
            inside = small[labels == i].astype(float)
            ring = cv2.dilate(comp, np.ones((5, 5), np.uint8), iterations=2) - comp
            outside = small[y0:y0 + h, x0:x0 + w][ring > 0].astype(float)
            contrast = abs(inside.mean() - outside.mean()) if outside.size else 0.0
            out.append({"polarity": polarity, "area": area, "r": r_eq * scale,
                        "centre": (cents[i] + 0.5) * scale - 0.5, "circularity": circ,
                        "touches": touches, "contrast": contrast, "r_ok": r_min <= r_eq <= r_max,
                        "bbox_full": (x0 * scale, y0 * scale, w * scale, h * scale),
                        "fill": area / float(w * h)})
    return out


def _choose(cands, settings: DetectSettings):
    good = [c for c in cands if c["circularity"] >= settings.min_circularity
            and c["contrast"] >= settings.min_contrast and c["fill"] > 0.6]
    # The background of one polarity is a big non-circular component; discs only.
    if not good:
        return None, "no sphere"
    sized = [c for c in good if c["r_ok"]]
    if not sized:
        return None, "wrong apparent size"
    full = [c for c in sized if not c["touches"]]
    if not full:
        return None, "cut by border"
    # Two discs of comparable size and the same polarity: ambiguous.
    full.sort(key=lambda c: -c["area"])
    same = [c for c in full if c["polarity"] == full[0]["polarity"]]
    if len(same) > 1 and same[1]["area"] > 0.25 * same[0]["area"]:
        return None, "two spheres"
    return full[0], "ok"


def _bilinear(I, u, v):
    """Bilinear samples of the float image `I` at (u, v) (exact weights, unlike cv2.remap's
    5-bit fixed point)."""
    H, W = I.shape
    u = np.clip(u, 0, W - 1.001)
    v = np.clip(v, 0, H - 1.001)
    u0, v0 = u.astype(np.intp), v.astype(np.intp)
    du, dv = u - u0, v - v0
    flat = I.ravel()
    idx = v0 * W + u0
    top = flat[idx] + du * (flat[idx + 1] - flat[idx])
    bot = flat[idx + W] + du * (flat[idx + W + 1] - flat[idx + W])
    return top + dv * (bot - top)


def _edge_points(img, centre, r, n_rays, half_window: float = 3.0):
    """Sub-pixel edge points on radial profiles.

    On each ray from the coarse centre, the half-level crossing nearest the
    coarse radius locates the edge to a pixel or so; it is then refined by the
    first-moment (area) estimator in a window of +-`half_window` px around it:
    for a step blurred by any symmetric kernel, ``t0 = a + integral of
    (I - outer) / (inner - outer)`` over ``[a, b]``. That estimator is
    insensitive to where the samples fall, so the pixel-locking of a single
    interpolated crossing (about 0.05 px per point) is halved and averages out.
    """
    th = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    c, s = np.cos(th), np.sin(th)
    span = max(8.0, 0.08 * r)
    dt = 0.5
    t = np.arange(-span, span + dt, dt)  # samples along the ray, px
    # Work on a float copy of the region around the sphere only.
    H, W = img.shape
    m = int(r + span + half_window + 4)
    x0, y0 = max(int(centre[0]) - m, 0), max(int(centre[1]) - m, 0)
    x1, y1 = min(int(centre[0]) + m + 2, W), min(int(centre[1]) + m + 2, H)
    I = img[y0:y1, x0:x1].astype(np.float64)
    cx, cy = centre[0] - x0, centre[1] - y0
    prof = _bilinear(I, cx + (r + t)[None, :] * c[:, None], cy + (r + t)[None, :] * s[:, None])
    k = max(3, len(t) // 8)
    inner = np.median(prof[:, :k], axis=1)
    outer = np.median(prof[:, -k:], axis=1)
    half = 0.5 * (inner + outer)
    above = (prof - half[:, None]) * np.sign(inner - outer)[:, None] > 0  # sphere side
    cross = above[:, :-1] & ~above[:, 1:]
    dist = np.where(cross, np.abs(t[:-1])[None, :], np.inf)
    j = np.argmin(dist, axis=1)
    i = np.flatnonzero(np.isfinite(dist[np.arange(n_rays), j]))
    j = j[i]
    p0, p1 = prof[i, j], prof[i, j + 1]
    frac = (half[i] - p0) / np.where(p1 != p0, p1 - p0, 1.0)
    r0 = r + t[j] + frac * dt
    # First-moment refinement around the crossing.
    tw = np.arange(-half_window, half_window + 1e-9, 0.25)
    rr = r0[:, None] + tw[None, :]
    pw = _bilinear(I, cx + rr * c[i, None], cy + rr * s[i, None])
    level = (pw - outer[i, None]) / (inner - outer)[i, None]
    r_edge = r0 - half_window + np.trapezoid(level, tw, axis=1)
    xs = centre[0] + r_edge * c[i]
    ys = centre[1] + r_edge * s[i]
    # Flatness of the disc: the level half-way to the centre against the level near the rim,
    # in units of the rim contrast. A flat disc gives the noise; a shaded sphere (Lambert's
    # cosine falls to the limb), a highlight or a gradient gives much more.
    contrast = max(float(np.median(np.abs(inner - outer)[i])), 1e-9)
    flat = _shading(I, cx, cy, r, span, contrast)
    return xs, ys, np.abs(inner - outer)[i], flat


def _basis_table(sigma: float, half: float, step: float = 0.02):
    """The limb model's blurred basis on a fine grid ``x`` [px] (edge at 0, inside x < 0):
    the step ``H(-x)``, the limb ``H(-x) sqrt(-x)`` and the ramp ``H(-x) (-x)``, each
    convolved with a Gaussian of sd `sigma` [px]."""
    from scipy.special import ndtr

    x = np.arange(-half - 6 * sigma, half + 6 * sigma + step, step)
    u = np.clip(-x, 0, None)
    k = np.arange(-6 * sigma, 6 * sigma + step, step)
    g = np.exp(-0.5 * (k / sigma) ** 2)
    g /= g.sum()
    return x, ndtr(-x / sigma), np.convolve(np.sqrt(u), g, mode="same"), \
        np.convolve(u, g, mode="same")


def _fit_limb_edges(prof, t, sigmas=(0.6, 1.0, 1.6, 2.5, 3.5), step: float = 0.1):
    """The edge position on every profile under the limb model (variable projection).

    Parameters
    ----------
    prof : ndarray, shape (n_rays, n_t), [grey levels]
    t : ndarray, shape (n_t,), [px]
        Sample positions along the rays.
    sigmas : tuple of float, [px]
        Candidate blurs; the one with the smallest total residual is the image's.

    Returns
    -------
    t0 : ndarray, shape (n_rays,), [px]
        Edge position per ray: the best of a grid of candidates (`step`), refined by a
        parabola through the residuals of its neighbours.
    sigma : float, [px]
    rss : ndarray, shape (n_rays,)
        Residual sum of squares at the chosen grid point.
    """
    grid = np.arange(t[0] + 4, t[-1] - 3, step)
    PP = np.sum(prof * prof, axis=1)
    curves = {}
    for sigma in sigmas:
        x_f, s_f, q_f, r_f = _basis_table(sigma, half=(t[-1] - t[0]) + 2)
        rss = np.empty((len(grid), len(prof)))
        for k, t0 in enumerate(grid):
            x = t - t0
            B = np.column_stack([np.ones_like(x), x, np.interp(x, x_f, s_f),
                                 np.interp(x, x_f, q_f), np.interp(x, x_f, r_f)])
            Q, _ = np.linalg.qr(B)
            proj = Q.T @ prof.T
            rss[k] = PP - np.sum(proj * proj, axis=0)
        curves[sigma] = rss
    sigma = min(curves, key=lambda s_: float(np.sum(np.min(curves[s_], axis=0))))
    rss = curves[sigma]
    j = np.clip(np.argmin(rss, axis=0), 1, len(grid) - 2)
    cols = np.arange(len(prof))
    y0, y1, y2 = rss[j - 1, cols], rss[j, cols], rss[j + 1, cols]
    den = y0 - 2 * y1 + y2
    frac = np.where(den > 0, 0.5 * (y0 - y2) / np.where(den > 0, den, 1.0), 0.0)
    return grid[j] + np.clip(frac, -1, 1) * step, sigma, y1


def _coarse_silhouette(I, cx, cy, r, n_rays: int = 720, reach: float = 1.6):
    """Centre and radius [px] of the circle through the outermost departure from the local
    background on rays from (cx, cy) out to `reach` r (a shaded limb is dimmer than the disc's
    middle, so a threshold on the whole disc finds too small a circle)."""
    th = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    cs, sn = np.cos(th), np.sin(th)
    t = np.arange(0.2 * r, reach * r, 0.5)
    prof = _bilinear(I, cx + t[None, :] * cs[:, None], cy + t[None, :] * sn[:, None])
    k = max(5, len(t) // 6)
    bg = np.median(prof[:, -k:], axis=1)
    noise = 1.4826 * np.median(np.abs(prof[:, -k:] - bg[:, None]), axis=1) + 1e-6
    inside = np.median(prof[:, :k], axis=1)
    sign = np.sign(np.median(inside - bg))
    thr = np.maximum(6 * noise, 0.25 * np.abs(inside - bg))
    dep = (prof - bg[:, None]) * sign > thr[:, None]
    idx = np.where(dep.any(axis=1), len(t) - 1 - np.argmax(dep[:, ::-1], axis=1), -1)
    ok = idx > 0
    x, y = cx + t[idx[ok]] * cs[ok], cy + t[idx[ok]] * sn[ok]
    keep = np.ones(len(x), bool)
    for _ in range(3):  # algebraic circle fit, outliers out
        A = np.column_stack([x[keep], y[keep], np.ones(keep.sum())])
        sol = np.linalg.lstsq(A, x[keep] ** 2 + y[keep] ** 2, rcond=None)[0]
        xc, yc = sol[0] / 2, sol[1] / 2
        rc = np.sqrt(sol[2] + xc * xc + yc * yc)
        d = np.abs(np.hypot(x - xc, y - yc) - rc)
        keep = d < max(3 * 1.4826 * np.median(d), 1.0)
    return xc, yc, rc


def _shaded_edge_points(img, centre, r, n_rays: int = 1440):
    """Edge points of a shaded sphere: the silhouette, not the half-level step.

    The coarse disc is refined to the outermost departure from the local
    background (a shaded limb is dimmer than the disc's middle), then on
    every radial profile the edge is fitted with a limb model: background
    ``b0 + b1 x`` outside, and inside a jump plus ``sqrt(u)`` (Lambert's
    cosine at the limb) and a ramp in the depth ``u``, all blurred by one
    Gaussian whose width is chosen for the image (variable projection over
    a grid of edge positions, refined by a parabola). Returns the points
    and the angle of each ray.
    """
    I = img.astype(np.float64)
    cx, cy = centre
    for reach in (2.0, 1.4):
        cx, cy, r = _coarse_silhouette(I, cx, cy, r, reach=reach)
    th = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    cs, sn = np.cos(th), np.sin(th)
    t = np.arange(-16, 16.01, 0.5)
    prof = _bilinear(I, cx + (r + t)[None, :] * cs[:, None], cy + (r + t)[None, :] * sn[:, None])
    t0, _, _ = _fit_limb_edges(prof, t)
    re = r + t0
    k = max(3, len(t) // 8)
    contrast = np.abs(np.median(prof[:, :k], axis=1) - np.median(prof[:, -k:], axis=1))
    return cx + re * cs, cy + re * sn, contrast, th


def _half_rim_spread(und, th, radius_mm):
    """Largest lateral distance [mm] between the centres fitted to opposite half rims
    (left against right, top against bottom). A correctly placed silhouette gives the same
    centre from every half; an edge biased by a terminator or a side light does not."""
    out = 0.0
    for a, b in ((np.cos(th) > 0, np.cos(th) < 0), (np.sin(th) > 0, np.sin(th) < 0)):
        ca = centre_from_conic(fit_conic_robust(und[a, 0], und[a, 1])[0], radius_mm)
        cb = centre_from_conic(fit_conic_robust(und[b, 0], und[b, 1])[0], radius_mm)
        if ca is None or cb is None:
            return np.inf
        out = max(out, float(np.hypot(*(ca - cb)[:2])))
    return out


def _shading(I, cx, cy, r, span, contrast, sectors: int = 16) -> float:
    """How far the disc is from flat: per angular sector, the mean grey level of the pixels
    half-way to the centre (0.35-0.65 r) minus that of the rim annulus just inside the edge
    window, as a fraction of the rim contrast; the worst sector counts. A sector whose
    difference is within 5 standard errors of its pixels' noise counts as flat."""
    H, W = I.shape
    yy, xx = np.mgrid[0:H, 0:W]
    dx, dy = xx - cx, yy - cy
    rad = np.hypot(dx, dy)
    sec = ((np.arctan2(dy, dx) + np.pi) / (2 * np.pi) * sectors).astype(int) % sectors
    worst = 0.0
    bands = [(rad >= 0.35 * r) & (rad <= 0.65 * r), (rad >= r - span) & (rad <= r - 0.5 * span)]
    stats = []
    for band in bands:
        k, v = sec[band], I[band]
        n = np.bincount(k, minlength=sectors)
        m = np.bincount(k, v, minlength=sectors) / np.maximum(n, 1)
        var = np.bincount(k, v * v, minlength=sectors) / np.maximum(n, 1) - m * m
        stats.append((m, np.sqrt(np.clip(var, 0, None) / np.maximum(n, 1)), n))
    (m1, e1, n1), (m2, e2, n2) = stats
    for k in range(sectors):
        if n1[k] < 10 or n2[k] < 10:
            continue
        d = abs(m1[k] - m2[k])
        if d > 5 * np.hypot(e1[k], e2[k]):
            worst = max(worst, d / contrast)
    return float(worst)


def measure_sphere(img, camera: Camera, diameter_mm: float,
                   settings: DetectSettings | None = None) -> Measurement:
    """Detect the sphere in `img` and return its centre in the camera frame.

    Never raises for a bad image: the status says what went wrong.
    """
    import cv2

    st = settings or DetectSettings()
    if img is None:
        return Measurement("unreadable image")
    img = np.asarray(img)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if img.shape != (camera.height, camera.width):
        return Measurement(f"image is {img.shape[1]}x{img.shape[0]}, the camera file says "
                           f"{camera.width}x{camera.height}")
    R = 0.5 * diameter_mm
    blob, status = _choose(_candidates(img, camera, R, st), st)
    if blob is None:
        return Measurement(status)
    xs, ys, contrast, flatness = _edge_points(img, blob["centre"], blob["r"], st.n_rays)
    if len(xs) < 20:
        return Measurement("no edge")
    shaded = flatness > st.max_shading
    if shaded:
        # The flat-disc edge sits at the step between two levels; under shading that step is
        # not where the silhouette is, and the conic still fits it perfectly. The limb model
        # places the silhouette instead; where even it does not hold (a terminator across the
        # disc, a side light), the half rims disagree and the status says so.
        xs, ys, contrast, rays = _shaded_edge_points(img, blob["centre"], blob["r"])
    if float(np.median(contrast)) < st.min_contrast:
        return Measurement("low contrast")
    H, W = img.shape
    if (xs.min() < st.border_margin or ys.min() < st.border_margin
            or xs.max() > W - 1 - st.border_margin or ys.max() > H - 1 - st.border_margin):
        return Measurement("cut by border")
    # Saturation: a clipped sphere's edge profile is flattened.
    x0, y0, w, h = blob["bbox_full"]
    roi = img[max(y0, 0):y0 + h, max(x0, 0):x0 + w]
    if np.mean((roi == 255) | (roi == 0)) > st.saturation_fraction:
        return Measurement("saturated")
    pts = np.column_stack([xs, ys]).astype(np.float64).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    und = cv2.undistortPoints(pts, camera.K, camera.dist, criteria=crit).reshape(-1, 2)
    a, keep = fit_conic_robust(und[:, 0], und[:, 1])
    c = centre_from_conic(a, R)
    if shaded and c is not None:
        spread_px = _half_rim_spread(und, rays, R) * camera.f / c[2]
        if not spread_px <= st.max_half_rim_spread_px:
            return Measurement("shaded sphere", n_edge=int(keep.sum()))
    if c is None:
        return Measurement("no sphere (edge is not an ellipse)")
    rms = float(np.sqrt(np.mean(_sampson(a, und[keep, 0], und[keep, 1]) ** 2)) * camera.f)
    naive, e_centre, axes = naive_centre(a, R)
    ellipse = {"centre_px": (camera.K[:2, :2] @ e_centre + camera.K[:2, 2]).tolist(),
               "axes_px": (axes * camera.f).tolist(),
               "conic_normalized": [float(v) for v in a]}
    if not (st.z_range[0] <= c[2] <= st.z_range[1]):
        return Measurement("wrong apparent size", edge_rms_px=rms, n_edge=int(keep.sum()))
    return Measurement("ok", c, naive, rms, int(keep.sum()), ellipse)
