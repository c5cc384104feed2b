"""What the arm's own uncertainty does to the hand-eye mount.

The refinement of :func:`symcal.vision.handeye.hand_eye` holds the arm fixed
(the nominal, or a calibrated one). Its corner covariance ``s^2 (J^T J)^-1``
says how well the views fix the mount *on that arm*; but the mount and the
arm's last joints trade off, so an arm known only to some covariance
``Sigma_p`` leaves the mount known only to that as well. With the unknowns
``u`` of the refinement at the minimum of ``|r(u, p)|^2``, the implicit
function gives ``du/dp = -(J^T J)^-1 J^T dr/dp``, and the mount's covariance
is the sum of both parts (``dr/dp`` by central differences of the flange
frames, the arm's parameters in file units [mm, deg]).

The arm's covariance is a solve's (``Result.covariance``) on a calibrated
arm, or the model's declared prior (its ``sd``) on the nominal arm. The
mount's own parameters in the model (the last link's ``a_n`` and the tool
row) are left out: they are what the step measures.
"""

from __future__ import annotations

import numpy as np

__all__ = ["arm_covariance", "propagate_arm", "views_verdict", "arm_verdict"]


def arm_covariance(model, covariance=None) -> tuple:
    """The arm's parameter covariance ``(names, matrix)`` [mm, deg] the mount inherits.

    Parameters
    ----------
    model : RobotModel
    covariance : dict, optional
        ``{"names", "matrix"}`` of a solve (:attr:`symcal.fit.result.Result.covariance`);
        None: the model's prior (its declared ``sd`` per parameter), if any.

    Returns
    -------
    names : list of str
        The arm's parameters (the mount's own, ``a<n>`` and the tool's, left out).
    matrix : ndarray, shape (k, k)
    """
    n = model.n_joints
    mount = {f"a{n}"} | {f"{k}{n + 1}" for k in ("theta", "d", "a", "alpha", "beta")}
    geometric = set(model.parameter_names[:5 * (n + 1)])
    if covariance and covariance.get("names") and covariance.get("matrix") is not None:
        names = list(covariance["names"])
        C = np.array(covariance["matrix"], float)
    else:
        names = list(model.prior)
        C = np.diag([float(model.prior[k]) ** 2 for k in names]) if names else np.zeros((0, 0))
    keep = [i for i, k in enumerate(names) if k in geometric and k not in mount]
    C = C[np.ix_(keep, keep)] if keep else np.zeros((0, 0))
    return [names[i] for i in keep], np.nan_to_num(C)


def propagate_arm(residuals, u, jac, model, p_file, q, names, C_arm) -> np.ndarray:
    """The covariance of the refinement's unknowns `u` that the arm's `C_arm` gives.

    Parameters
    ----------
    residuals : callable
        ``residuals(u, Finv) -> r`` [px] with the flange frames' inverses `Finv`.
    u : ndarray, shape (k,)
        The refinement's solution.
    jac : ndarray, shape (m, k)
        Its Jacobian at `u`.
    model : RobotModel
    p_file : ndarray or None
        The arm's parameter vector [mm, deg] (None: the nominal).
    q : ndarray, shape (n_views, n_joints), [deg]
    names : list of str
    C_arm : ndarray, shape (len(names), len(names)), [mm, deg]

    Returns
    -------
    ndarray, shape (k, k)
    """
    from ..kinematics.chain import Chain

    if not names:
        return np.zeros((len(u), len(u)))
    chain = Chain(model)
    p0 = np.array(model.nominal_vector() if p_file is None else p_file, float).ravel()
    h = 1e-4
    Jp = np.zeros((jac.shape[0], len(names)))
    for j, name in enumerate(names):
        cols = []
        for s in (h, -h):
            p = p0.copy()
            p[model.index(name)] += s
            F = chain.flange_pose(q, p)
            cols.append(residuals(u, [np.linalg.inv(T) for T in F]))
        Jp[:, j] = (cols[0] - cols[1]) / (2 * h)
    G = -np.linalg.pinv(jac.T @ jac) @ (jac.T @ Jp)
    return G @ C_arm @ G.T


def arm_verdict(verdict, reason, sigma, corner_noise, std, model) -> tuple:
    """``arm errors`` when the corners scatter beyond the corner noise, or when the arm's
    uncertainty (`std`: the part of the mount's std it gives) alone leaves the mount known no
    better than the views must know it (:func:`symcal.vision.handeye.mount_std_limits`)."""
    from .handeye import mount_std_limits

    if sigma > 2 * corner_noise:
        return "arm errors", (
            f"the corners scatter {sigma:.2f} px, more than twice the {corner_noise:g} px of a "
            "sharp board: the nominal arm is off (or the joints do not belong to the images); "
            "this mount is a start, off by up to the arm's errors: calibrate with it, then run "
            "camera handeye again on the calibrated arm (--result)")
    lim_mm, lim_deg = mount_std_limits(model)
    worst_mm = max(std[k] for k in ("x", "y", "z"))
    worst_deg = max(std[k] for k in ("rx", "ry", "rz"))
    if verdict == "ok" and (worst_mm > lim_mm or worst_deg > lim_deg):
        return "arm errors", (
            f"the arm's uncertainty alone leaves the mount known to {worst_mm:.3f} mm and "
            f"{worst_deg:.4f} deg (1 std), above {lim_mm:.3f} mm and {lim_deg:.4f} deg: this "
            "mount is a start: calibrate with it, then run camera handeye again on the "
            "calibrated arm (--result)")
    return verdict, reason


def views_verdict(spread, std, condition, model, n_views) -> tuple:
    """``("ok", "")`` or ``("poor views", what to add)``."""
    from .handeye import MIN_SPREAD_DEG, mount_std_limits

    lim_mm, lim_deg = mount_std_limits(model)
    worst_mm = max(std[k] for k in ("x", "y", "z"))
    worst_deg = max(std[k] for k in ("rx", "ry", "rz"))
    if not np.isfinite(condition) or condition > 1e10:
        return "poor views", (f"the views do not determine the mount (condition "
                              f"{condition:.3g}): {advice(spread)}")
    if spread[1] < MIN_SPREAD_DEG:
        return "poor views", (f"the flange turns by {spread[1]:.1f} deg rms about its second "
                              f"axis (at least {MIN_SPREAD_DEG:g} needed): {advice(spread)}")
    if worst_mm > lim_mm or worst_deg > lim_deg:
        return "poor views", (f"the mount's std (at the corner noise of a sharp board) is "
                              f"{worst_mm:.3f} mm and {worst_deg:.4f} deg, "
                              f"above {lim_mm:.3f} mm and {lim_deg:.4f} deg (a tenth of the "
                              f"solve's bounds at 3 std): add views ({n_views} now, 15 to 25 "
                              "usual), tilt them more, bring the board closer")
    return "ok", ""


def advice(spread) -> str:
    """What to add to views whose rotations `spread` [deg] leave the mount free."""
    from .handeye import MIN_SPREAD_DEG

    if spread[0] < MIN_SPREAD_DEG:
        return ("the views are nearly parallel: tilt the camera by 20-40 deg towards the "
                "board from at least three directions, and roll it about the optical axis")
    return ("the views turn about one axis only: add views tilted about a second, "
            "distinct axis (tilt towards the board from other sides, roll about the optical "
            "axis)")
