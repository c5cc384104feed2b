"""What one image can tell: the predicted std of its sphere centre, and the rim's blur.

The centre comes from a conic fitted to the rim's edge points. Its covariance
is propagated from the edge points' own scatter, without a constant tuned on
any camera:

- the edge noise ``sigma`` is the RMS of the points' Sampson distances to the
  fitted conic;
- neighbouring edge points share pixels (there are more rays than rim
  pixels) and blur, so their errors are correlated: the effective number of
  independent points is ``n / (1 + 2 sum rho_k)``, with ``rho_k`` the
  residuals' autocorrelation around the rim at lag ``k`` (summed while it
  stays positive: Geyer's initial positive sequence);
- a conic fitted to a near-circular rim responds only to the rim's low
  Fourier modes (size, shift, ellipticity: ``k <= 2``; ``k = 3`` is kept as a
  check). The centre's response to each mode is measured by refitting with
  the rim displaced by that mode, and each mode's coefficient has variance
  ``sigma^2 / (n_eff mean(m^2))`` under noise.
"""

from __future__ import annotations

import numpy as np

from .conic import _ellipse_params, _fit_conic, _sampson, centre_from_conic

__all__ = ["centre_covariance", "effective_points", "step_blur"]

#: Fourier modes of the rim displacement whose effect on the centre is propagated.
MODES = 3


def effective_points(r_ordered) -> float:
    """Effective number of independent values in a circular sequence (Geyer's initial
    positive sequence of its autocorrelation)."""
    r = np.asarray(r_ordered, float) - np.mean(r_ordered)
    n = len(r)
    var = float(np.mean(r * r))
    if n < 8 or var <= 0:
        return float(n)
    spec = np.abs(np.fft.rfft(r)) ** 2
    acf = np.fft.irfft(spec, n) / (n * var)  # circular autocorrelation, acf[0] = 1
    total = 0.0
    for k in range(1, n // 4):
        if acf[k] <= 0:
            break
        total += acf[k]
    return float(n / (1.0 + 2.0 * total))


def centre_covariance(x, y, a, radius_mm: float):
    """Covariance [mm^2] of the sphere centre fitted to the edge points (x, y).

    Parameters
    ----------
    x, y : ndarray
        The kept edge points in normalized image coordinates.
    a : ndarray, shape (6,)
        The conic fitted to them.
    radius_mm : float

    Returns
    -------
    cov : ndarray, shape (3, 3), or None when the conic gives no centre
    sigma : float
        The edge points' RMS distance to the conic (normalized units).
    n_eff : float
    """
    c0 = centre_from_conic(a, radius_mm)
    if c0 is None or len(x) < 12:
        return None, float("nan"), float("nan")
    d = _sampson(a, x, y)
    sigma = float(np.sqrt(np.mean(d * d)))
    e, _ = _ellipse_params(a)
    th = np.arctan2(y - e[1], x - e[0])
    order = np.argsort(th)
    n_eff = min(effective_points(d[order]), float(len(x)))
    rad = np.hypot(x - e[0], y - e[1])
    nx, ny = (x - e[0]) / rad, (y - e[1]) / rad
    eps = max(sigma, 1e-4 * float(np.median(rad)))
    cov = np.zeros((3, 3))
    modes = [np.ones_like(th)]
    for k in range(1, MODES + 1):
        modes += [np.cos(k * th), np.sin(k * th)]
    for m in modes:
        c_hi = centre_from_conic(_fit_conic(x + eps * m * nx, y + eps * m * ny), radius_mm)
        c_lo = centre_from_conic(_fit_conic(x - eps * m * nx, y - eps * m * ny), radius_mm)
        if c_hi is None or c_lo is None:
            return None, sigma, n_eff
        g = (c_hi - c_lo) / (2 * eps)
        cov += np.outer(g, g) * sigma ** 2 / (n_eff * float(np.mean(m * m)))
    return cov, sigma, n_eff


def step_blur(level, t, noise_var=0.0) -> np.ndarray:
    """The sd [px] of a Gaussian-blurred step from its normalized profiles.

    `level` (rays, samples) runs from 1 inside to 0 outside across the edge,
    sampled at `t` [px]; for ``level = Phi(-(t - t0) / s)`` the integral of
    ``level (1 - level)`` is ``s / sqrt(pi)``. With noise of variance
    `noise_var` (in level units) on every sample, ``E[L (1 - L)]`` is the noise-free
    value less ``noise_var``, added back here, so that the estimate does not grow
    with the length of the profile.
    """
    lv = np.asarray(level, float)
    return np.sqrt(np.pi) * np.clip(np.trapezoid(lv * (1.0 - lv) + noise_var, t, axis=-1),
                                    0.0, None)
