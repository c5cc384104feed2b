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
from .conic import _sampson, centre_from_conic, fit_cone, fit_conic_robust, naive_centre
from .edges import _edge_points
from .limb import LIMB_SIGMAS, _shaded_edge_points
from .quality import centre_covariance

__all__ = ["Measurement", "DetectSettings", "measure_sphere"]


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
        Status ``low contrast`` below this median step across the rim (on a shaded
        sphere, the step at the silhouette: see :attr:`Measurement.contrast`).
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
        accepts; a sector's change counts only beyond 5 standard errors of its
        pixels' noise. Default 0: the flat-disc model is used only where the
        disc is flat within its noise. Under any real shading the half-level
        edge moves inward while the conic still fits it perfectly (5% of
        shading cost 40-55 um in depth on the shaded renderer, unseen by the
        edge residual), so the silhouette is then placed by a limb model
        (:func:`symcal.vision.limb._shaded_edge_points`).
    max_half_rim_spread_px : float, [px]
        With the limb model, the centres fitted to opposite half rims must
        agree to this, in image pixels (a correct silhouette gives one centre;
        a terminator or a side light biases one side). Otherwise the status
        is ``shaded sphere``.
    max_std_mm : float, [mm]
        Status ``uncertain`` when the predicted lateral std of the centre (the
        larger of x and y) is above this. 0.015 mm keeps three std inside the
        0.05 mm at which a centre is grossly wrong for a calibration.
    min_rim_fraction : float
        Status ``partial rim`` when the conic kept edge points on fewer than
        this share of the rays (an occluded, clipped or cluttered rim).
    max_blur_px : float or None, [px]
        Status ``blurred`` above this blur (the sd of a Gaussian step). None:
        where the edge model stops holding, i.e. where the profile's levels
        are no longer settled (flat disc: 3/4 of the profile's half length
        over 2.33 sd, the 1% point; limb model: its widest blur).
    """

    n_rays: int = 2880
    z_range: tuple = (30.0, 2000.0)
    min_contrast: float = 20.0
    min_circularity: float = 0.75
    saturation_fraction: float = 0.2
    border_margin: float = 3.0
    max_shading: float = 0.0
    max_half_rim_spread_px: float = 1.0
    max_std_mm: float = 0.015
    min_rim_fraction: float = 0.75
    max_blur_px: float | None = None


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
    std_xyz : ndarray, shape (3,), [mm]
        Predicted standard deviation of ``xyz`` from the edge fit's own scatter
        (:mod:`symcal.vision.quality`): what noise alone would move it by.
    blur_px : float
        The rim's blur, the sd [px] of a Gaussian step.
    rim_fraction : float
        The share of the rays around the silhouette whose edge point the conic kept.
    contrast : float, [grey levels]
        The median step across the rim: on a shaded sphere, the limb model's step at
        the silhouette (the limb's own grey level against the ground's), which a limb
        that fades into the ground has none of, however bright the disc's middle.
    """

    status: str
    xyz: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    naive_xyz: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    edge_rms_px: float = float("nan")
    n_edge: int = 0
    ellipse: dict = field(default_factory=dict)
    std_xyz: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    blur_px: float = float("nan")
    rim_fraction: float = float("nan")
    contrast: float = float("nan")

    @property
    def ok(self) -> bool:
        return self.status == "ok"


# -- image processing -----------------------------------------------------------------
def _candidates(img, camera: Camera, radius_mm, settings: DetectSettings):
    import cv2

    H, W = img.shape
    scale = max(1, int(np.ceil(max(H, W) / 640)))
    small = cv2.resize(img, (W // scale, H // scale), interpolation=cv2.INTER_AREA)
    # Pixel noise (a sensor's, a path tracer's) frays the thresholded outline and
    # inflates its perimeter, so a disc looks less circular than it is: the
    # candidates are found on a lightly smoothed copy (the edges are placed later,
    # on the full image).
    small = cv2.GaussianBlur(small, (0, 0), 1.5)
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
            sides = int(x0 <= 0) + int(y0 <= 0) + int(x0 + w >= small.shape[1]) \
                + int(y0 + h >= small.shape[0])
            touches = sides > 0
            if sides >= 3:  # the background round a disc, not a disc cut by the border
                continue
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


def measure_sphere(img, camera: Camera, diameter_mm: float,
                   settings: DetectSettings | None = None) -> Measurement:
    """Detect the sphere in `img` and return its centre in the camera frame.

    Never raises for a bad image: the status says what went wrong.

    Parameters
    ----------
    img : ndarray, shape (height, width) or (height, width, 3)
        A grey (or BGR) image of the camera's size.
    camera : Camera
    diameter_mm : float, [mm]
    settings : DetectSettings, optional

    Returns
    -------
    Measurement
        The centre ``x, y, z`` [mm] in the camera frame, its predicted std [mm], the status.
    """
    st = settings or DetectSettings()
    img, refused = _as_grey(img, camera)
    if refused:
        return Measurement(refused)
    R = 0.5 * diameter_mm
    blob, status = _choose(_candidates(img, camera, R, st), st)
    if blob is None:
        return Measurement(status)
    xs, ys, contrast, flatness, blur, max_blur = _edge_points(img, blob["centre"], blob["r"],
                                                              st.n_rays)
    if len(xs) < 20:
        return Measurement("no edge")
    shaded = flatness > st.max_shading
    n_rays = st.n_rays
    if shaded:
        # The flat-disc edge sits at the step between two levels; under shading that step is
        # not where the silhouette is, and the conic still fits it perfectly. The limb model
        # places the silhouette instead; where even it does not hold (a terminator across the
        # disc, a side light), the half rims disagree and the status says so.
        xs, ys, contrast, rays, blur, half_window = _shaded_edge_points(img, blob["centre"],
                                                                        blob["r"])
        n_rays, max_blur = len(rays), 0.99 * LIMB_SIGMAS[-1]
    if st.max_blur_px is not None:
        max_blur = st.max_blur_px
    refused = _refuse(img, blob, xs, ys, contrast, st)
    if refused:
        return Measurement(refused, blur_px=blur, contrast=float(np.median(contrast)))
    und = _undistort(camera, xs, ys)
    a, keep = fit_conic_robust(und[:, 0], und[:, 1])
    c = centre_from_conic(a, R)
    rim_fraction = float(keep.sum()) / n_rays
    if rim_fraction < st.min_rim_fraction:  # before the half rims: a cut rim also biases them
        return Measurement("partial rim", n_edge=int(keep.sum()), rim_fraction=rim_fraction)
    spread_mm = 0.0
    if shaded and not blur <= max_blur:
        # blurred beyond the limb model's widest blur: its half rims cannot agree either
        return Measurement("blurred", n_edge=int(keep.sum()), blur_px=blur,
                           rim_fraction=rim_fraction)
    if shaded and c is not None:
        spread_mm = _half_rim_spread(und, rays, c, R)
        spread_px = spread_mm * camera.f / c[2]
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
    cov, _, _ = centre_covariance(und[keep, 0], und[keep, 1], a, R)
    std = np.sqrt(np.clip(np.diag(cov), 0, None)) if cov is not None else np.full(3, np.nan)
    if shaded:
        std = _limb_std(std, spread_mm, _window_shift(camera, half_window, c, R))
    quality = {"blur_px": blur, "rim_fraction": rim_fraction,
               "contrast": float(np.median(contrast))}
    status = _gate(std, quality, max_blur, st)
    return Measurement(status, c if status == "ok" else np.full(3, np.nan), naive, rms,
                       int(keep.sum()), ellipse, std, **quality)


def _as_grey(img, camera):
    """`img` as a uint8 grey image of the camera's size, or ``None`` and the status."""
    import cv2

    if img is None:
        return None, "unreadable image"
    img = np.asarray(img)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if img.shape != (camera.height, camera.width):
        return None, (f"image is {img.shape[1]}x{img.shape[0]}, the camera file says "
                      f"{camera.width}x{camera.height}")
    return img, None


def _limb_std(std, spread_mm, window_shift):
    """The limb model's own error added to the centre's std [mm].

    Under a correct edge model opposite half rims give one centre up to noise, and so do
    profiles of half the length; their disagreement bounds the bias of the whole rim's
    centre (laterally and in depth)."""
    std = std.copy()
    std[:2] = np.hypot(std[:2], 0.5 * spread_mm)
    return np.hypot(std, window_shift)


def _refuse(img, blob, xs, ys, contrast, st) -> str:
    """Why the edge points cannot be used (low contrast, cut, saturated), or ''."""
    if float(np.median(contrast)) < st.min_contrast:
        return "low contrast"
    H, W = img.shape
    if (xs.min() < st.border_margin or ys.min() < st.border_margin
            or xs.max() > W - 1 - st.border_margin or ys.max() > H - 1 - st.border_margin):
        return "cut by border"
    # Saturation: a clipped sphere's edge profile is flattened.
    x0, y0, w, h = blob["bbox_full"]
    roi = img[max(y0, 0):y0 + h, max(x0, 0):x0 + w]
    if np.mean((roi == 255) | (roi == 0)) > st.saturation_fraction:
        return "saturated"
    return ""


def _gate(std, quality, max_blur, st) -> str:
    """``ok``, or why the centre is not to be trusted although it was measured."""
    if quality["rim_fraction"] < st.min_rim_fraction:
        return "partial rim"
    if not quality["blur_px"] <= max_blur:
        return "blurred"
    if not max(std[0], std[1]) <= st.max_std_mm:
        return "uncertain"
    return "ok"


def _undistort(camera, xs, ys) -> np.ndarray:
    """Edge points [px] -> normalized undistorted image coordinates, shape (n, 2)."""
    import cv2

    pts = np.column_stack([xs, ys]).astype(np.float64).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    return cv2.undistortPoints(pts, camera.K, camera.dist, criteria=crit).reshape(-1, 2)


def _window_shift(camera, points, c, radius_mm) -> np.ndarray:
    """|centre from the half-length profiles - centre `c`| per coordinate [mm] (inf: none)."""
    und = _undistort(camera, *points)
    c_half = centre_from_conic(fit_conic_robust(und[:, 0], und[:, 1])[0], radius_mm)
    return np.full(3, np.inf) if c_half is None else np.abs(c_half - c)


def _half_rim_spread(und, th, c, radius_mm):
    """Largest lateral distance [mm] between the centres fitted to opposite half rims
    (left against right, top against bottom). A correctly placed silhouette gives the same
    centre from every half, up to the halves' noise; an edge biased by a terminator or a
    side light does not. Each half's centre is the cone of its points, from the whole
    rim's centre `c` (:func:`symcal.vision.conic.fit_cone`: the three coordinates that half
    a rim fixes, where a general conic's five are barely fixed by it, so the halves' noise
    is that of the rim's, not many times it)."""
    out = 0.0
    for a, b in ((np.cos(th) > 0, np.cos(th) < 0), (np.sin(th) > 0, np.sin(th) < 0)):
        ca = fit_cone(und[a, 0], und[a, 1], radius_mm, c)[0]
        cb = fit_cone(und[b, 0], und[b, 1], radius_mm, c)[0]
        if ca is None or cb is None:
            return np.inf
        out = max(out, float(np.hypot(*(ca - cb)[:2])))
    return out
