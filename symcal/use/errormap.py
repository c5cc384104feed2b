"""The error map: where in the workspace the nominal model is wrong, and by how much.

Random configurations inside the joint limits are evaluated with the nominal
and the calibrated model (and the truth, when known). The position error
``|FK_calibrated(q) - FK_nominal(q)|`` is what a controller with the nominal
model commits at ``q``. The errors are binned on horizontal slabs of the
workspace (at the quartiles of the tool height) into ``n_grid x n_grid``
cells, by the nominal tool position.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.chain import Chain
from ..kinematics.model import RobotModel

__all__ = ["error_map", "tool_position_std_from_covariance", "CELL_SAMPLES"]

#: Configurations per cell the default grid aims at (the mean of ~40 has a fifth of the
#: spread of one configuration's error).
CELL_SAMPLES = 40


def tool_position_std_from_covariance(model: RobotModel, calibrated: RobotModel, covariance: dict,
                                      q_deg) -> np.ndarray:
    """Predicted std [mm] of the calibrated tool position at each configuration.

    ``sqrt(trace(J C J^T))`` with ``C`` the result's named covariance of the
    identified parameters [mm, deg] and ``J`` the tool-position Jacobian at the
    calibrated parameters: the radial (3-D) std. NaN at every configuration
    when the covariance has an unidentifiable (null) entry.

    Parameters
    ----------
    covariance : dict
        ``{names, matrix}`` of a :class:`~symcal.fit.result.Result`.
    q_deg : ndarray, shape (n, n_joints), [deg]
    """
    names = list(covariance.get("names") or [])
    if not names:
        return np.full(len(np.atleast_2d(q_deg)), np.nan)
    C = np.array(covariance["matrix"], dtype=float)
    if not np.all(np.isfinite(C)):
        return np.full(len(np.atleast_2d(q_deg)), np.nan)
    model = model.with_term_structure(calibrated)
    chain = Chain(model)
    cols = [model.parameter_names.index(n) for n in names]
    unit = np.where([model.is_angle(n) for n in names], np.pi / 180.0, 1.0)
    J = chain.tool_position_jacobian(q_deg, calibrated.nominal_vector())[:, :, cols] * unit
    return np.sqrt(np.clip(np.einsum("mij,jk,mik->m", J, C, J), 0.0, None))


def _rotation_angle(Ra, Rb) -> np.ndarray:
    R = np.swapaxes(Ra, -1, -2) @ Rb
    c = np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def error_map(nominal: RobotModel, calibrated: RobotModel, truth: RobotModel | None = None,
              n_poses: int = 20000, n_grid: int | None = None, seed: int = 0,
              covariance: dict | None = None) -> dict:
    """Position and orientation error over the workspace.

    With `covariance` (a result's), also the predicted std of the calibrated
    tool position (:func:`tool_position_std_from_covariance`) per cell,
    ``std_mm``.

    Parameters
    ----------
    nominal, calibrated : RobotModel
        The controller's model and the calibration.
    truth : RobotModel, optional
        The true robot (simulation): adds the residual error.
    n_poses : int
        Random configurations inside the joint limits.
    n_grid : int, optional
        Cells per axis of each plane; by default as many as leave about
        :data:`CELL_SAMPLES` configurations a cell in the thinnest slab (at most
        25): a cell's mean over a handful of configurations, which reach it in
        very different orientations, is mostly the spread of the orientations.
    seed : int
        Seed of the configurations.
    covariance : dict, optional
        A result's ``covariance``.

    Returns
    -------
    dict
        ``summary`` (means and maxima [mm], [deg]), ``histogram`` samples, and
        ``planes``: one entry per slab with ``z_mm``, the cell edges
        ``x_edges``, ``y_edges`` [mm] and the mean error per cell
        ``nominal_mm`` (and ``residual_mm`` with a truth), NaN where empty.
    """
    rng = np.random.default_rng(seed)
    lim = nominal.limits
    q = rng.uniform(lim[:, 0], lim[:, 1], (n_poses, nominal.n_joints))
    chain = Chain(nominal.with_term_structure(calibrated))
    T_nom = chain.tool_pose(q)
    T_cal = chain.tool_pose(q, calibrated.nominal_vector())
    e_nom = np.linalg.norm(T_cal[:, :3, 3] - T_nom[:, :3, 3], axis=1)
    r_nom = _rotation_angle(T_cal[:, :3, :3], T_nom[:, :3, :3])
    e_res = None
    if truth is not None:
        T_true = Chain(nominal.with_term_structure(truth)).tool_pose(q, truth.nominal_vector())
        e_res = np.linalg.norm(T_cal[:, :3, 3] - T_true[:, :3, 3], axis=1)
    e_std = None
    if covariance:
        e_std = tool_position_std_from_covariance(nominal, calibrated, covariance, q)
    planes = _planes(T_nom[:, :3, 3], {"nominal_mm": e_nom, "residual_mm": e_res,
                                       "std_mm": e_std}, n_grid)
    summary = {"n": int(n_poses), "nominal_mean_mm": float(e_nom.mean()),
               "nominal_max_mm": float(e_nom.max()), "nominal_mean_deg": float(r_nom.mean()),
               "nominal_max_deg": float(r_nom.max())}
    if e_res is not None:
        summary.update({"residual_mean_mm": float(e_res.mean()),
                        "residual_max_mm": float(e_res.max())})
    if e_std is not None:
        summary.update({"std_mean_mm": float(np.mean(e_std)), "std_max_mm": float(np.max(e_std))})
    hist = {"nominal_mm": e_nom[:5000].tolist()}
    if e_res is not None:
        hist["residual_mm"] = e_res[:5000].tolist()
    return {"summary": summary, "planes": planes, "histogram": hist}


def _planes(P, errors: dict, n_grid) -> list:
    """Three horizontal slabs through the tool positions `P` (mm), each with the mean of every
    error of `errors` (``{key: per-configuration values or None}``) per grid cell."""
    lo, hi = np.percentile(P, 5, axis=0), np.percentile(P, 95, axis=0)
    z_levels = np.percentile(P[:, 2], [25, 50, 75])
    half = 0.1 * (hi[2] - lo[2])
    if n_grid is None:
        thin = min(int(np.sum(np.abs(P[:, 2] - z) < half)) for z in z_levels)
        n_grid = int(np.clip(np.sqrt(thin / CELL_SAMPLES), 3, 25))
    x_edges = np.linspace(lo[0], hi[0], n_grid + 1)
    y_edges = np.linspace(lo[1], hi[1], n_grid + 1)
    planes = []
    for z in z_levels:
        sel = np.abs(P[:, 2] - z) < half
        plane = {"z_mm": float(z), "slab_mm": float(2 * half), "n": int(sel.sum()),
                 "x_edges": x_edges.tolist(), "y_edges": y_edges.tolist()}
        for key, e in errors.items():
            if e is None:
                continue
            s, _, _ = np.histogram2d(P[sel, 0], P[sel, 1], [x_edges, y_edges], weights=e[sel])
            n, _, _ = np.histogram2d(P[sel, 0], P[sel, 1], [x_edges, y_edges])
            with np.errstate(invalid="ignore", divide="ignore"):
                plane[key] = np.where(n > 0, s / n, np.nan).T.tolist()  # rows: y
        planes.append(plane)
    return planes
