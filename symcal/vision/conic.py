"""The conic of the silhouette, and the exact sphere centre from its cone.

The conic is the cone of rays tangent to the sphere,
``Q ~ c c^T - (|c|^2 - R^2) I``, in normalized image coordinates. Its
eigenvector with the eigenvalue of the odd sign is the direction of the centre
``c``; the ratio of the eigenvalues gives ``|c|^2 = R^2 (1 - lambda_double /
lambda_single)``. This is exact under perspective, off axis too.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fit_conic_robust", "centre_from_conic", "naive_centre", "fit_cone"]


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


def fit_cone(x, y, radius_mm: float, c0, rounds: int = 4, k: float = 3.5,
             iterations: int = 20):
    """The centre [mm] of the sphere of known radius whose cone of tangent rays best fits the
    points (x, y) (normalized image coordinates), from the start `c0`.

    A sphere's centre has three coordinates, where a general conic has five, so part of
    a rim (a half, say) still fixes it. Each point's unit ray ``d`` meets the cone where
    ``d . c = sqrt(|c|^2 - R^2)``: Gauss-Newton on those residuals [mm], the points beyond
    `k` robust sds out, `rounds` times.

    Returns
    -------
    c : ndarray, shape (3,), or None when the fit leaves the sphere behind the camera or
        around it
    keep : ndarray of bool, shape (n,)
    """
    d = np.column_stack([x, y, np.ones_like(x)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    c = np.asarray(c0, float).copy()
    keep = np.ones(len(d), bool)
    for r in range(rounds + 1):
        for _ in range(iterations):
            h2 = c @ c - radius_mm ** 2
            if not h2 > 0:
                return None, keep
            h = np.sqrt(h2)
            step = np.linalg.lstsq(d[keep] - c / h, h - d[keep] @ c, rcond=None)[0]
            c = c + step
            if np.linalg.norm(step) < 1e-12 * np.linalg.norm(c):
                break
        h2 = c @ c - radius_mm ** 2
        if not (h2 > 0 and c[2] > 0 and np.all(np.isfinite(c))):
            return None, keep
        res = np.abs(d @ c - np.sqrt(h2))
        new = res <= k * (1.4826 * np.median(res[keep]) + 1e-15)
        if r == rounds or new.sum() < 6 or np.array_equal(new, keep):
            break
        keep = new
    return c, keep
