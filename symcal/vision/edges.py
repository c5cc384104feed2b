"""Edge points of the sphere's rim, in pixels, from radial profiles.

A flat disc's edge is the half-level crossing refined by the first moment
(:func:`_edge_points`). A shaded sphere's rim is placed by a limb model fitted
to each profile (:func:`symcal.vision.limb._shaded_edge_points`): a blurred step plus the
``sqrt`` fall-off of Lambert's cosine at the limb, so that smooth shading
cannot move the edge; the step is the limb's own contrast against the ground
(never of the other sign) and is reported as the rim contrast, so a limb that
fades into the ground is ``low contrast`` however bright the disc's middle.
:func:`_shading` tells the two cases apart and the detector checks that the
two halves of the rim agree. A ground at the
black (or white) end of an integer image's range has its noise cut off
there; the flat-disc model then takes its level from a censored fit and
removes the cut-off's lift of the edge's tail (:func:`_censored_level`).
"""

from __future__ import annotations

import numpy as np

from .quality import step_blur

#: A Gaussian-blurred step is within 1% of its levels beyond this many sds of the edge.
BLUR_SETTLED = 2.326
#: The ground's level is fitted as censored when at least this share of its pixels sits at
#: an end of the integer range (below it the median is the level either way).
CENSORED_SHARE = 0.05
#: The flat-disc profiles are taken again, this many times longer than the blur needs, when
#: the blur measured on them is more than 1 / WIDEN_AT of the longest they can hold.
WIDEN_AT = 1.5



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


def _remap(I, u, v):
    """Bilinear samples as :func:`_bilinear`, by ``cv2.remap`` (weights in steps of 1/32 px:
    for the coarse silhouette, whose circle needs a pixel's precision, not a hundredth),
    the image's edge repeated beyond it."""
    import cv2

    return cv2.remap(np.asarray(I, np.float32), u.astype(np.float32), v.astype(np.float32),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)


def _edge_points(img, centre, r, n_rays, half_window: float = 3.0):
    """Sub-pixel edge points on radial profiles.

    On each ray from the coarse centre, the half-level crossing nearest the
    coarse radius locates the edge to a pixel or so; it is then refined by the
    first-moment (area) estimator in a window of +-`half_window` px around it:
    for a step blurred by any symmetric kernel, ``t0 = a + integral of
    (I - outer) / (inner - outer)`` over ``[a, b]``. That estimator is
    insensitive to where the samples fall, so the pixel-locking of a single
    interpolated crossing (about 0.05 px per point) is halved and averages out.

    The profiles reach 8 px or 8% of the radius either side, whichever is more;
    where the blur measured on them is near the most they can hold (which
    underestimates it: their ends are not yet the levels), and the disc is
    flat within its noise even for a blur :data:`WIDEN_AT` times wider, they
    are taken again, that many times longer than the blur needs, reaching at
    most half-way to the disc's centre. A disc with any shading keeps its short
    profiles: the limb model measures it, and where the flat-disc model is
    forced on it (``max_shading``), its blur gate refuses it.
    """
    span = max(8.0, 0.08 * r)
    out = _edge_points_span(img, centre, r, n_rays, half_window, span, WIDEN_AT)
    near_limit = np.isfinite(out[4]) and out[4] * WIDEN_AT > out[5]
    if near_limit and out[3] <= 0.0 and span < 0.5 * r:
        wide = min(WIDEN_AT * BLUR_SETTLED * out[4] / 0.75, 0.5 * r)
        out = _edge_points_span(img, centre, r, n_rays, half_window, max(wide, span))
    return out


def _censored_level(I, cx, cy, r_in, r_out, info, min_share: float = CENSORED_SHARE):
    """The ground's grey level in the annulus ``r_in..r_out`` [px] round (cx, cy) when its
    noise is cut off at an end of the integer range (`info`): the mean of a normal
    distribution fitted to the pixels by maximum likelihood, those at the end counted as
    censored there (a Tobit fit; the end's pixels stand for values below end + 0.5). None
    when fewer than `min_share` of the pixels sit at either end (the median is then the
    level, as for any ground)."""
    from scipy.optimize import minimize
    from scipy.special import log_ndtr

    H, W = I.shape
    y0, y1 = int(max(cy - r_out - 1, 0)), int(min(cy + r_out + 2, H))
    x0, x1 = int(max(cx - r_out - 1, 0)), int(min(cx + r_out + 2, W))
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d = np.hypot(xx - cx, yy - cy)
    v = I[y0:y1, x0:x1][(d >= r_in) & (d <= r_out)]
    if len(v) < 50:
        return None
    for end, sign in ((info.min, 1.0), (info.max, -1.0)):
        at = v == end
        if at.mean() < min_share:
            continue
        free = sign * (v[~at] - end)  # distances from the end, into the range
        if len(free) < 10:
            return None

        def nll(z):
            mu, sd = z[0], np.exp(z[1])
            return (0.5 * np.sum(((free - mu) / sd) ** 2) + len(free) * z[1]
                    - at.sum() * log_ndtr((0.5 - mu) / sd))

        z = minimize(nll, [float(np.mean(free)), np.log(max(float(np.std(free)), 0.5))],
                     method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6}).x
        return float(end + sign * z[0]), float(np.exp(z[1])), float(end), sign
    return None


def _censored_mean(mu, sd, end, sign):
    """Expected grey level of a pixel whose value is ``rint(mu + noise)`` cut at `end`
    (`sign` +1: the range's minimum), for `mu` [grey levels] and noise sd `sd`."""
    from scipy.special import ndtr

    u = sign * (np.asarray(mu, float) - end)  # into the range
    k = np.arange(1, int(np.max(u) + 8 * sd) + 2)
    # a non-negative integer variable's mean is the sum over k >= 1 of P(X >= k)
    tail = ndtr((u[..., None] - (k - 0.5)) / sd).sum(axis=-1)
    return end + sign * tail


def _censored_lift(censored, contrast, blur, d):
    """How much a cut-off end lifts the mean of a blurred step's pixels at distances `d`
    [px] from the edge (outside d > 0): ``g(mu(d)) - mu(d)``, ``mu`` the step from the
    ground's level to ``level + contrast`` at the pixels' own blur (the measured one less the
    bilinear samples' 1/6 px^2), ``g`` :func:`_censored_mean`."""
    from scipy.special import ndtr

    level, sd, end, sign = censored
    s_pix = np.sqrt(max(blur * blur - 1.0 / 6.0, 0.05))
    mu = level + contrast * ndtr(-np.asarray(d, float) / s_pix)
    return _censored_mean(mu, sd, end, sign) - mu


def _uncensored(censored, contrast, full, t, noise_var, blur, r_edge, half_window):
    """The blur and the edges of a profile whose ground is cut off at an end of the range.

    The edge's dark tail is cut off too, which lifts its mean: the pixels across the
    profile see g(mu(d)), g the cut-off pixel's mean and mu(d) the blurred step, where
    the estimators assume mu(d). The lift of the step with the blur measured so far is
    removed from the profiles (`full`, in level units) before the blur is measured again,
    and from the moment estimate of the edge (the same for every ray).
    """
    lift = _censored_lift(censored, contrast, blur, t)
    blur = float(np.median(step_blur(full - lift[None, :] / contrast, t, noise_var)))
    tw_fine = np.linspace(-half_window, half_window, 601)
    r_edge = r_edge - np.trapezoid(_censored_lift(censored, contrast, blur, tw_fine),
                                   tw_fine) / contrast
    return blur, r_edge


def _edge_points_span(img, centre, r, n_rays, half_window, span, widen=1.0):
    """:func:`_edge_points` on profiles of +-`span` px. With `widen` > 1, the flatness is
    judged as for a blur that many times the measured one, where that blur is near the
    most the profiles hold."""
    th = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    c, s = np.cos(th), np.sin(th)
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
    censored = None
    if img.dtype.kind in "ui":
        # A ground at the black (or white) end of the range has its noise cut off there:
        # the samples' median is then not the level the edge pixels, well inside the
        # range, are seen against.
        censored = _censored_level(I, cx, cy, r + 0.75 * span, r + span, np.iinfo(img.dtype))
        if censored is not None:
            outer = np.full_like(outer, censored[0])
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
    # The blur from the whole profile (+-span), which holds the blurred step entirely.
    full = (prof[i] - outer[i, None]) / (inner - outer)[i, None]
    # the samples' noise [level units] from the profiles' ends, where the levels are read
    ends = np.concatenate([full[:, :k] - np.median(full[:, :k], axis=1, keepdims=True),
                           full[:, -k:] - np.median(full[:, -k:], axis=1, keepdims=True)], axis=1)
    noise_var = float(np.mean(ends ** 2)) if len(i) else 0.0
    if censored is not None:  # the cut-off end's scatter is not the noise's: the other end's
        noise_var = float(np.mean(ends[:, :k] ** 2)) if len(i) else 0.0
    blur = float(np.median(step_blur(full, t, noise_var))) if len(i) else float("nan")
    if censored is not None and np.isfinite(blur):
        contrast_i = float(np.median((inner - outer)[i]))
        blur, r_edge = _uncensored(censored, contrast_i, full, t, noise_var, blur, r_edge,
                                   half_window)
    if np.isfinite(blur):
        # A blurred disc's step sits inside its rim by s^2 / (2 r) (the curvature of the
        # blurred edge), s the sd of the blur in the image plane: the measured width less
        # the 1-D smoothing of the bilinear samples along the ray (variance 1/6 px^2).
        r_edge = r_edge + max(blur * blur - 1.0 / 6.0, 0.0) / (2.0 * r_edge)
    xs = centre[0] + r_edge * c[i]
    ys = centre[1] + r_edge * s[i]
    # Flatness of the disc: the level half-way to the centre against the level near the rim,
    # in units of the rim contrast. A flat disc gives the noise; a shaded sphere (Lambert's
    # cosine falls to the limb), a highlight or a gradient gives much more.
    contrast = max(float(np.median(np.abs(inner - outer)[i])), 1e-9)
    band_blur = blur if np.isfinite(blur) else 0.0
    if band_blur * widen > 0.75 * span / BLUR_SETTLED:
        band_blur *= widen
    flat = _shading(I, cx, cy, r, span, contrast, band_blur)
    # The levels are read at |t| >= 3/4 span: a blur wider than BLUR_SETTLED there is not
    # the step the moment estimator assumes (its level still 1% off).
    return xs, ys, np.abs(inner - outer)[i], flat, blur, 0.75 * span / BLUR_SETTLED



def _shading(I, cx, cy, r, span, contrast, blur: float = 0.0, sectors: int = 16) -> float:
    """How far the disc is from flat: per angular sector, the mean grey level of the pixels
    half-way to the centre (0.35-0.65 r) minus that of a rim annulus (half a profile span
    wide) inside the edge window or, if wider, where the blurred step has settled (3 blur sds), as a
    fraction of the rim contrast; the worst sector counts. A sector whose difference is
    within 5 standard errors of its pixels' noise counts as flat. The rim annulus stops at
    the half-way band; infinite when less than half of it is left (a blur that wide leaves
    no flat part to compare with)."""
    H, W = I.shape
    yy, xx = np.mgrid[0:H, 0:W]
    dx, dy = xx - cx, yy - cy
    rad = np.hypot(dx, dy)
    sec = ((np.arctan2(dy, dx) + np.pi) / (2 * np.pi) * sectors).astype(int) % sectors
    worst = 0.0
    inner = r - max(0.5 * span, 3.0 * blur)
    outer_edge = max(inner - 0.5 * span, 0.65 * r)
    if inner - outer_edge < 0.25 * span:
        # the rim's transition reaches the half-way band: nothing there to call flat
        return float("inf")
    bands = [(rad >= 0.35 * r) & (rad <= 0.65 * r), (rad >= outer_edge) & (rad <= inner)]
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
