"""Where the spheres stand: their centres in the base frame from a few images each.

Each image of a sphere gives its exact centre in the camera frame (the
silhouette cone, :func:`symcal.vision.detect.measure_sphere`) with a
predicted std; the nominal arm at the image's joints and the hand-eye mount
``X`` carry it into the base frame, ``P_i = F(q_i) X m_i``. The centre is
the information-weighted mean of the ``P_i`` (each with its std rotated into
the base frame: the stand-off is the weak direction of one image, which
views from other directions pin down).

Its std adds, to the images' own, what they cannot average out:

- the scatter of the ``P_i`` beyond their predicted std (the nominal arm's
  own errors, a wrong joint angle), by the chi-square of the mean when it
  exceeds its degrees of freedom;
- the mount's covariance (:attr:`symcal.vision.handeye.HandEyeResult.cov`),
  common to every image, propagated to the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Located", "locate_sphere", "MIN_IMAGES"]

#: Images of a sphere that a centre needs at least (two directions pin the stand-off).
MIN_IMAGES = 2


@dataclass(frozen=True)
class Located:
    """One sphere's centre.

    Attributes
    ----------
    centre : ndarray, shape (3,), [mm]
        In the base frame.
    cov : ndarray, shape (3, 3), [mm^2]
    std : ndarray, shape (3,), [mm]
    n_images : int
        Images measured ``ok`` and used.
    spread_mm : float
        Rms distance of the single-image centres from the mean.
    chi2_dof : float
        Their scatter against their predicted std (about 1 when the arm and
        the images agree).
    """

    centre: np.ndarray
    cov: np.ndarray
    std: np.ndarray
    n_images: int
    spread_mm: float
    chi2_dof: float


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0.0]])


def locate_sphere(xyz, std_xyz, flange, X, mount_cov=None, name: str = "sphere") -> Located:
    """The centre of one sphere from its camera-frame measurements.

    Parameters
    ----------
    xyz : ndarray, shape (m, 3), [mm]
        Measured centres in the camera frame.
    std_xyz : ndarray, shape (m, 3), [mm]
        Their predicted std (the detector's).
    flange : ndarray, shape (m, 4, 4), [mm]
        Flange frames of the images (the nominal arm at their joints).
    X : ndarray, shape (4, 4), [mm]
        The camera in the flange frame.
    mount_cov : ndarray, shape (6, 6), optional
        Covariance of the mount's rotation [rad] and translation [mm] in the
        flange frame (the hand-eye result's first six unknowns).
    """
    xyz, std_xyz = np.atleast_2d(xyz), np.atleast_2d(std_xyz)
    m = len(xyz)
    if m < MIN_IMAGES:
        raise InputError(f"sphere {name}: {m} image(s) measured; a centre needs at least "
                         f"{MIN_IMAGES} from different directions")
    Rx, tx = X[:3, :3], X[:3, 3]
    m_fl = xyz @ Rx.T + tx                                  # in the flange frames
    P = np.einsum("mij,mj->mi", flange[:, :3, :3], m_fl) + flange[:, :3, 3]
    info, rhs = np.zeros((3, 3)), np.zeros(3)
    for i in range(m):
        R = flange[i, :3, :3] @ Rx
        W = R @ np.diag(1.0 / np.maximum(std_xyz[i], 1e-6) ** 2) @ R.T
        info += W
        rhs += W @ P[i]
    cov = np.linalg.inv(info)
    c = cov @ rhs
    d = P - c
    chi2 = float(sum(d[i] @ (flange[i, :3, :3] @ Rx @ np.diag(
        1.0 / np.maximum(std_xyz[i], 1e-6) ** 2) @ Rx.T @ flange[i, :3, :3].T) @ d[i]
        for i in range(m)))
    dof = 3 * (m - 1)
    ratio = chi2 / dof if dof else 1.0
    cov = cov * max(1.0, ratio)
    if mount_cov is not None:
        # dP_i = R_F (-[R_X m_i]x drot + dt): common to every image, so averaged as a mean
        J = np.mean([flange[i, :3, :3] @ np.hstack([-_skew(Rx @ xyz[i]), np.eye(3)])
                     for i in range(m)], axis=0)
        cov = cov + J @ np.asarray(mount_cov, float) @ J.T
    return Located(c, cov, np.sqrt(np.diag(cov)), m,
                   float(np.sqrt(np.mean(np.sum(d ** 2, axis=1)))), ratio)
