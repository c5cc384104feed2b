"""The limb model of a shaded sphere's rim, in pixels, from radial profiles.

A shaded sphere's rim is placed by a limb model fitted to each profile
(:func:`_shaded_edge_points`): a blurred step plus the ``sqrt`` fall-off of Lambert's
cosine at the limb and a ramp, so that smooth shading cannot move the edge; the step is the
limb's own contrast against the ground (never of the other sign) and is reported as the rim
contrast, so a limb that fades into the ground is ``low contrast`` however bright the disc's
middle. The flat-disc edge model and the shading test that chooses between the two are in
:mod:`symcal.vision.edges`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .edges import _bilinear, _remap

#: Parabola steps that refine the limb model's blur between its grid values.
REFINE_SIGMA = 3
#: The blurs [px] the limb model chooses from.
LIMB_SIGMAS = (0.6, 1.0, 1.6, 2.5, 3.5)
#: The limb model's profiles reach this far either side of the coarse silhouette [px].
LIMB_HALF_SPAN = 16.0
#: The limb model tries edge positions this far [px] beyond those found on its coarse grid
#: (the coarse grid's step and the blur's pull on the edge, about a pixel, twice over).
WINDOW_MARGIN = 2.0


@lru_cache(maxsize=32)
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


def _edge_window(sub, t, grid, PPs, sigma, polarity):
    """The stretch of `grid` [px] where the edges lie: every 4th grid point tried on the
    rays `sub` at blur `sigma`; their 1st-99th percentile widened by :data:`WINDOW_MARGIN`."""
    coarse = grid[::4]
    j = np.argmin(_limb_rss(sub, t, sigma, coarse, PPs, polarity), axis=0)
    lo, hi = np.percentile(coarse[j], [1, 99])
    keep = (grid >= lo - WINDOW_MARGIN) & (grid <= hi + WINDOW_MARGIN)
    return (float(grid[keep][0]), float(grid[keep][-1])) if keep.sum() >= 3 else None


def _fit_limb_edges(prof, t, sigmas=LIMB_SIGMAS, step: float = 0.1, window=None):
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
    window : (float, float)
        The stretch of positions [px] the candidates covered (pass it on to place
        edges of the same rim under other settings). Only positions where the edges
        lie are tried: found on a 4 times coarser grid (:func:`_edge_window`), or
        `window` when given; a ray whose edge lies outside (an outlier of the rim)
        gets the window's end.
    jump : ndarray, shape (n_rays,), [grey levels]
        The step at the silhouette (the sphere's side positive; zero where the limb fades
        into the ground): the limb's own contrast against the ground.
    """
    grid = np.arange(t[0] + 4, t[-1] - 3, step)
    PP = np.sum(prof * prof, axis=1)
    # The blur is one number for the whole image: choose it on a subset of the rays (every
    # k-th, about 256 of them), then place every ray's edge under it.
    k = max(1, len(prof) // 256)
    pol = _polarity(prof)
    sub, PPs, pols = prof[::k], PP[::k], pol[::k]
    if window is None:
        window = _edge_window(sub, t, grid, PPs, sigmas[len(sigmas) // 2], pols)
    if window is not None:
        inside = (grid >= window[0] - 1e-9) & (grid <= window[1] + 1e-9)
        if inside.sum() >= 3:
            grid = grid[inside]
    # (rss, step) per blur tried; on every ray already when the subset is every ray
    curves = {sigma: _limb_rss(sub, t, sigma, grid, PPs, pols, with_step=True) for sigma in sigmas}
    total = {s_: float(np.sum(np.min(c_[0], axis=0))) for s_, c_ in curves.items()}
    order = sorted(curves)
    b = order.index(min(total, key=total.get))
    for _ in range(REFINE_SIGMA):
        # The edge depends on the blur to a tenth of a pixel: refine the grid's best blur by
        # a parabola in log(sigma) through it and its neighbours, while that lowers the residual.
        if not 0 < b < len(order) - 1:
            break
        xs = np.log(order[b - 1:b + 2])
        ys = np.array([total[s_] for s_ in order[b - 1:b + 2]])
        den = (xs[0] - xs[1]) * (xs[0] - xs[2]) * (xs[1] - xs[2])
        A = (xs[2] * (ys[1] - ys[0]) + xs[1] * (ys[0] - ys[2]) + xs[0] * (ys[2] - ys[1])) / den
        Bc = (xs[2] ** 2 * (ys[0] - ys[1]) + xs[1] ** 2 * (ys[2] - ys[0])
              + xs[0] ** 2 * (ys[1] - ys[2])) / den
        if not A > 0:
            break
        s_new = float(np.exp(np.clip(-Bc / (2 * A), xs[0], xs[2])))
        if min(abs(s_new / s_ - 1) for s_ in order) < 1e-3:
            break
        curves[s_new] = _limb_rss(sub, t, s_new, grid, PPs, pols, with_step=True)
        total[s_new] = float(np.sum(np.min(curves[s_new][0], axis=0)))
        order = sorted(curves)
        b = order.index(min(total, key=total.get))
    sigma = order[b]
    rss, jump = curves[sigma] if k == 1 else _limb_rss(prof, t, sigma, grid, PP, pol,
                                                       with_step=True)
    j = np.clip(np.argmin(rss, axis=0), 1, len(grid) - 2)
    cols = np.arange(len(prof))
    y0, y1, y2 = rss[j - 1, cols], rss[j, cols], rss[j + 1, cols]
    den = y0 - 2 * y1 + y2
    frac = np.where(den > 0, 0.5 * (y0 - y2) / np.where(den > 0, den, 1.0), 0.0)
    return (grid[j] + np.clip(frac, -1, 1) * step, sigma, y1, (float(grid[0]), float(grid[-1])),
            jump[j, cols])


def _limb_basis(t, sigma, grid):
    """The limb model's basis (grid, samples, 5) at blur `sigma` [px] for edges at `grid` [px]:
    the background's level and slope, the blurred step, limb and ramp."""
    x_f, s_f, q_f, r_f = _basis_table(sigma, half=(t[-1] - t[0]) + 2)
    x = t[None, :] - np.asarray(grid, float)[:, None]  # (grid, samples)
    return np.stack([np.ones_like(x), x, np.interp(x, x_f, s_f), np.interp(x, x_f, q_f),
                     np.interp(x, x_f, r_f)], axis=-1)


def _polarity(prof):
    """+1 where the profile's inner end (the sphere) is above its outer end (the ground)."""
    k = max(3, prof.shape[1] // 8)
    return np.sign(np.median(prof[:, :k], axis=1) - np.median(prof[:, -k:], axis=1))


def _limb_rss(prof, t, sigma, grid, PP, polarity=None, with_step: bool = False):
    """Residual sum of squares (grid, rays) of the limb model at blur `sigma` [px]: every
    candidate edge position's basis at once (stacked QR), projected on every ray.

    The step at the silhouette is the limb's own grey level against the ground's, so it
    has the sign of the sphere's contrast (`polarity`, per ray: :func:`_polarity`), or is
    zero where the limb fades into the ground: a step of the other sign, with the limb
    term rising out of it, draws the silhouette outside the sphere (on a path-traced
    sphere under a ring light, a pixel outside). Where the free fit's step has the other
    sign, the fit without a step is taken (the least squares with that one coefficient
    bounded at zero): its residual is the free fit's plus ``beta^2 / V``, ``beta`` the
    step's coefficient and ``V`` its diagonal element of ``(B^T B)^-1``. With `with_step`,
    also the step [grey levels, the sphere's side positive] (grid, rays), zero where
    bounded."""
    B = _limb_basis(t, sigma, grid)
    Q, Rm = np.linalg.qr(B)
    proj = np.swapaxes(Q, 1, 2) @ prof.T  # (grid, 5, rays)
    rss = PP[None, :] - np.sum(proj * proj, axis=1)
    w = np.linalg.inv(Rm)[:, 2, :]  # the step's row of R^-1, (grid, 5)
    step = np.einsum("gk,gkr->gr", w, proj)
    pol = _polarity(prof) if polarity is None else polarity
    wrong = step * pol[None, :] < 0
    rss = rss + np.where(wrong, step * step / np.sum(w * w, axis=1)[:, None], 0.0)
    return (rss, np.where(wrong, 0.0, step * pol[None, :])) if with_step else rss


def _coarse_silhouette(I, cx, cy, r, n_rays: int = 720, reach: float = 1.6):
    """Centre and radius [px] of the circle through the outermost departure from the local
    background, by more than 6 sds of its noise, on rays from (cx, cy) out to `reach` r (a
    shaded limb is dimmer than the disc's middle, so a threshold on the whole disc finds
    too small a circle; so does any share of the middle's contrast, where a side light
    leaves one side of the limb with a small step only)."""
    th = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    cs, sn = np.cos(th), np.sin(th)
    t = np.arange(0.2 * r, reach * r, 0.5)
    prof = _remap(I, cx + t[None, :] * cs[:, None], cy + t[None, :] * sn[:, None])
    k = max(5, len(t) // 6)
    bg = np.median(prof[:, -k:], axis=1)
    noise = 1.4826 * np.median(np.abs(prof[:, -k:] - bg[:, None]), axis=1) + 1e-6
    inside = np.median(prof[:, :k], axis=1)
    sign = np.sign(np.median(inside - bg))
    thr = 6 * noise
    dep = (prof - bg[:, None]) * sign > thr[:, None]
    idx = np.where(dep.any(axis=1), len(t) - 1 - np.argmax(dep[:, ::-1], axis=1), -1)
    ok = idx > 0
    x, y = cx + t[idx[ok]] * cs[ok], cy + t[idx[ok]] * sn[ok]
    return _robust_circle(x, y, floor=1.0)


def _robust_circle(x, y, floor: float = 0.5):
    """Centre and radius [px] of the algebraic circle fit to (x, y), the points farther than
    3 robust sds (at least `floor` px) out, three times."""
    keep = np.ones(len(x), bool)
    for _ in range(3):
        A = np.column_stack([x[keep], y[keep], np.ones(keep.sum())])
        sol = np.linalg.lstsq(A, x[keep] ** 2 + y[keep] ** 2, rcond=None)[0]
        xc, yc = sol[0] / 2, sol[1] / 2
        rc = np.sqrt(sol[2] + xc * xc + yc * yc)
        d = np.abs(np.hypot(x - xc, y - yc) - rc)
        keep = d < max(3 * 1.4826 * np.median(d), floor)
    return xc, yc, rc


def _shaded_edge_points(img, centre, r, n_rays: int = 1440, sigmas=LIMB_SIGMAS):
    """Edge points of a shaded sphere: the silhouette, not the half-level step.

    The coarse disc is refined to the outermost departure from the local
    background (a shaded limb is dimmer than the disc's middle), then on
    every radial profile the edge is fitted with a limb model: background
    ``b0 + b1 x`` outside, and inside a jump plus ``sqrt(u)`` (Lambert's
    cosine at the limb) and a ramp in the depth ``u``, all blurred by one
    Gaussian whose width is chosen for the image (variable projection over
    a grid of edge positions, refined by a parabola); the jump has the sign
    of the sphere's contrast or is zero (:func:`_limb_rss`). A first pass on
    every 4th ray centres the profiles on the model's own silhouette, and the
    second places the edges. Returns the points, the jump on each ray (the
    rim contrast), the angle of each ray, the blur [px] the model chose
    (the largest of :data:`LIMB_SIGMAS` means the blur is at least that), and
    the points the same model (and blur) places from profiles half as long
    (:data:`LIMB_HALF_SPAN` / 2): where the model describes the rim, both
    give one silhouette up to noise; where it does not (a profile that
    shading shapes otherwise, a light off the axis), the edge moves with the
    window, and their disagreement is the model's own error. `sigmas`: the
    blurs [px] the model chooses from (one: a blur known otherwise).
    """
    # Work on the region the coarse silhouette's rays reach (2 r) only.
    H, W = img.shape
    m = int(2.0 * r) + 8
    x0, y0 = max(int(centre[0]) - m, 0), max(int(centre[1]) - m, 0)
    I = img[y0:min(int(centre[1]) + m + 2, H), x0:min(int(centre[0]) + m + 2, W)]
    I = I.astype(np.float64)
    cx, cy = centre[0] - x0, centre[1] - y0
    cx, cy, r = _coarse_silhouette(I, cx, cy, r, reach=2.0)
    th = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    cs, sn = np.cos(th), np.sin(th)
    t = np.arange(-LIMB_HALF_SPAN, LIMB_HALF_SPAN + 0.01, 0.5)
    for rays in (slice(None, None, 4), slice(None)):
        prof = _bilinear(I, cx + (r + t)[None, :] * cs[rays, None],
                         cy + (r + t)[None, :] * sn[rays, None])
        # the first pass only centres the profiles: one blur, the middle of the grid's
        t0, sigma, _, window, step = _fit_limb_edges(
            prof, t, sigmas=(sigmas[len(sigmas) // 2],) if rays.step else sigmas)
        if rays.step:
            # The coarse circle is where the limb first departs from the ground beyond its
            # noise: inside a limb that fades into the ground, by as much as the half-length
            # profiles reach. The profiles are centred on the model's own silhouette (from
            # every 4th ray), and the model fitted again.
            cx, cy, r = _robust_circle(cx + (r + t0) * cs[rays], cy + (r + t0) * sn[rays])
    inner = np.abs(t) <= 0.5 * LIMB_HALF_SPAN
    t_half = _fit_limb_edges(prof[:, inner], t[inner], sigmas=(sigma,), window=window)[0]
    re, re_half = r + t0, r + t_half
    cx, cy = cx + x0, cy + y0
    return (cx + re * cs, cy + re * sn, step, th, float(sigma),
            (cx + re_half * cs, cy + re_half * sn))
