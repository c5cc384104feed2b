"""Using a calibration on a controller that knows only its nominal model.

- **joints**: the joint angles with which the *calibrated* model reaches each
  target (inverse kinematics on the calibrated parameters).
- **cartesian**: the corrected target ``T' = FK_nominal(IK_calibrated(T))``:
  sent through the controller's own nominal IK, it gives those same joints.
- **joint offsets alone**: for controllers that accept only joint-zero
  offsets, the offsets that best reproduce the calibrated model, with the
  error they leave.

Targets are tool poses in the base frame, ``x, y, z`` [mm] and three angles
[deg] (or a quaternion), in one of :data:`CONVENTIONS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kinematics.chain import Chain
from ..errors import CampaignError, InputError
from ..kinematics.frames import rotation_from_rpy, rpy_from_rotation
from ..kinematics.model import RobotModel

__all__ = ["CONVENTIONS", "Targets", "targets_from_csv", "rotation_from_angles",
           "angles_from_rotation", "compensate", "joint_offsets_only", "check_compatible"]

#: Angle conventions: name -> (column names, description).
CONVENTIONS = {
    "rpy": (("rx", "ry", "rz"), "URDF roll-pitch-yaw, R = Rz(rz) Ry(ry) Rx(rx) [deg]"),
    "staubli": (("rx", "ry", "rz"), "Staubli, R = Rx(rx) Ry(ry) Rz(rz) [deg]"),
    "kuka": (("a", "b", "c"), "KUKA A-B-C, R = Rz(a) Ry(b) Rx(c) [deg]"),
    "abb": (("quat_w", "quat_x", "quat_y", "quat_z"), "ABB quaternion q1..q4 = w, x, y, z"),
}


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rotation_from_angles(values, convention: str) -> np.ndarray:
    """A rotation matrix from three angles [deg] (or a quaternion w, x, y, z)."""
    v = np.asarray(values, float)
    if convention == "abb":
        w, x, y, z = v / np.linalg.norm(v)
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    if convention == "rpy":  # (rx, ry, rz): Rz(rz) Ry(ry) Rx(rx)
        return rotation_from_rpy(np.radians(v))
    if convention == "kuka":  # (A, B, C): Rz(A) Ry(B) Rx(C), the same product
        return rotation_from_rpy(np.radians(v[::-1]))
    if convention == "staubli":
        a, b, c = np.radians(v)
        return _rx(a) @ _ry(b) @ _rz(c)
    raise InputError(f"unknown angle convention {convention!r} (known: {', '.join(CONVENTIONS)})")


def angles_from_rotation(R, convention: str) -> np.ndarray:
    """The inverse of :func:`rotation_from_angles` (angles in (-180, 180] deg)."""
    R = np.asarray(R, float)
    if convention == "abb":
        w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
        x = math.copysign(math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
        y = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
        z = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
        return np.array([w, x, y, z])
    if convention in ("rpy", "kuka"):
        rpy = np.degrees(rpy_from_rotation(R))
        return rpy if convention == "rpy" else rpy[::-1]
    if convention == "staubli":  # Rx(a) Ry(b) Rz(g)
        b = math.asin(max(-1.0, min(1.0, R[0, 2])))
        a = math.atan2(-R[1, 2], R[2, 2])
        g = math.atan2(-R[0, 1], R[0, 0])
        out = (a, b, g)
    else:
        raise InputError(f"unknown angle convention {convention!r}")
    return np.degrees(out)


@dataclass(frozen=True)
class Targets:
    """Tool targets read from a CSV.

    Attributes
    ----------
    T : ndarray, shape (n, 4, 4), [mm]
    q_ref : ndarray, shape (n, n_joints), [deg]
        Reference configurations (NaN where the row has none).
    line : ndarray of int, shape (n,)
    convention : str
    source : str
    """

    T: np.ndarray
    q_ref: np.ndarray
    line: np.ndarray
    convention: str
    source: str


def targets_from_csv(path, convention: str = "rpy", n_joints: int | None = None) -> Targets:
    """Read ``x,y,z,<angles>[,q1..qn]``; every error names the file, line and column.

    Parameters
    ----------
    path : str or path
        The targets CSV: position [mm], orientation [deg], optional joint references [deg].
    convention : str
        The angles' convention (``rpy``, ``staubli``, ...).
    n_joints : int, optional
        The robot's joints, for the optional reference columns.
    """
    from ..measurements.campaign import _show
    from ..measurements.campaign_csv import csv_table

    if convention not in CONVENTIONS:
        raise InputError(f"--angles {convention!r}: known conventions are "
                         f"{', '.join(CONVENTIONS)}")
    cols = ["x", "y", "z", *CONVENTIONS[convention][0]]
    file = str(path)
    line0, header, body = csv_table(path, "a targets file")
    if header[: len(cols)] != cols:
        raise CampaignError(f"expected the header to start with {','.join(cols)} (angles "
                            f"{convention}: {CONVENTIONS[convention][1]}), got "
                            f"{_show(','.join(header[:len(cols)]))}", file, line0, 1)
    extra = header[len(cols):]
    nq = len(extra)
    if extra != [f"q{i}" for i in range(1, nq + 1)]:
        raise CampaignError(f"after the pose columns only q1..qn may follow, got "
                            f"{_show(','.join(extra))}", file, line0, len(cols) + 1)
    if nq and n_joints is not None and nq != n_joints:
        raise CampaignError(f"{nq} joint columns, but the model has {n_joints} joints", file,
                            line0, len(cols) + 1)
    if not body:
        raise CampaignError("no targets: the file has a header only", file, line0)
    Ts, qs, lines, angles_all = [], [], [], []
    for line, fields in body:
        if len(fields) != len(header):
            raise CampaignError(f"{len(fields)} fields, the header has {len(header)}", file, line,
                                min(len(fields), len(header)) + 1)
        vals = []
        for j, f in enumerate(fields):
            try:
                v = float(f)
            except ValueError:
                raise CampaignError(f"{header[j]}: {_show(f)} is not a number", file, line,
                                    j + 1) from None
            if not math.isfinite(v):
                raise CampaignError(f"{header[j]}: {_show(f)} is not finite", file, line, j + 1)
            vals.append(v)
        ang = vals[3:len(cols)]
        if convention == "abb" and not np.linalg.norm(ang) > 1e-9:
            raise CampaignError("the quaternion is zero", file, line, 4)
        T = np.eye(4)
        T[:3, :3] = rotation_from_angles(ang, convention)
        T[:3, 3] = vals[:3]
        Ts.append(T)
        qs.append(vals[len(cols):] if nq else [math.nan] * (n_joints or 0))
        lines.append(line)
        angles_all.append(ang)
    from ..measurements.units import check_targets_units

    check_targets_units(np.array(Ts)[:, :3, 3], angles_all, file, CONVENTIONS[convention][0])
    return Targets(np.array(Ts), np.array(qs, float).reshape(len(Ts), -1), np.array(lines),
                   convention, file)


def check_compatible(nominal: RobotModel, calibrated: RobotModel, what: str) -> None:
    """The calibrated model must be the nominal one with other values."""
    if calibrated.n_joints != nominal.n_joints:
        raise InputError(f"{what}: {calibrated.n_joints} joints, but the nominal model has "
                         f"{nominal.n_joints}")
    if not np.allclose(calibrated.base, nominal.base, atol=1e-9):
        raise InputError(f"{what}: its base transform differs from the nominal model's")
    if calibrated.prismatic != nominal.prismatic:
        kinds = [", ".join(f"{j + 1}" for j, p in enumerate(m.prismatic) if p) or "none"
                 for m in (calibrated, nominal)]
        raise InputError(f"{what}: its prismatic joints ({kinds[0]}) are not the nominal "
                         f"model's ({kinds[1]})")
    dev = calibrated.nominal - nominal.nominal
    dev[:, [0, 3, 4]] = (dev[:, [0, 3, 4]] + 180.0) % 360.0 - 180.0
    if np.abs(dev[:, [1, 2]]).max() > 50 or np.abs(dev[:, [0, 3, 4]]).max() > 10:
        raise InputError(f"{what}: differs from the nominal model by more than 50 mm or 10 deg; "
                         "it is not a calibration of this model")
    if np.abs(dev).max() < 1e-9 and not getattr(calibrated, "terms", None):
        raise InputError(f"{what}: every parameter equals the nominal model's, so it is not a "
                         "calibration (a copy of the nominal?): give solve's --model-out")


def compensate(nominal: RobotModel, calibrated: RobotModel, targets: Targets,
               mode: str = "joints", branch: str = "nearest", q_ref=None, ik=None) -> dict:
    """Joint commands or corrected Cartesian targets for every target.

    Parameters
    ----------
    nominal, calibrated : RobotModel
        The controller's model, and the calibration.
    targets : Targets
        Tool targets [mm, deg] (:func:`targets_from_csv`).
    mode : {"joints", "cartesian"}
    branch : str
        ``nearest`` (each target takes the solution nearest the previous one,
        the first nearest `q_ref` or the row's own reference), ``all`` (every
        reachable branch), or a branch label such as ``front-up-noflip``.
    q_ref : ndarray, shape (n_joints,), [deg], optional
        The configuration the first target's nearest branch is judged from.
    ik : IK, optional
        The inverse kinematics of `calibrated`, built once and reused.

    Returns
    -------
    dict
        ``rows``: list of dicts ``{line, branch, q (deg), T_out (4x4, cartesian),
        error_mm, error_deg, ok, reason}``.
    """
    from ..kinematics.numik import ik_for

    if mode not in ("joints", "cartesian"):
        raise InputError(f"--mode must be joints or cartesian, got {mode!r}")
    chain = Chain(nominal.with_term_structure(calibrated))
    ik = ik or ik_for(chain)  # the closed form where it applies, else the numerical IK
    p_cal = calibrated.nominal_vector()
    res = ik.solve(targets.T, p_cal, q_ref_deg=q_ref)
    branches = tuple(res.labels)  # the closed form's eight, or the numerical IK's slots
    if branch not in ("nearest", "all") and branch not in branches:
        raise InputError(f"--branch {branch!r}: use nearest, all, or one of {', '.join(branches)}")
    rows = []
    prev = None if q_ref is None else np.asarray(q_ref, float)
    for i in range(len(targets.T)):
        ok = res.ok[i]
        if not ok.any():
            reasons = sorted({res.reason(i, b) for b in range(len(branches))})
            why = "no branch reaches it (" + ", ".join(reasons) + ")"
            if reasons == ["unreachable"]:
                gap = _reach_gap(chain, targets.T[i], p_cal)
                why = f"out of reach by {gap:.1f} mm (no branch reaches it)"
            rows.append({"line": int(targets.line[i]), "branch": None, "q": None, "ok": False,
                         "reason": why})
            continue
        if branch == "all":
            picks = list(np.flatnonzero(ok))
        elif branch == "nearest":
            ref = targets.q_ref[i] if targets.q_ref.size and np.all(np.isfinite(targets.q_ref[i])) \
                else prev
            if ref is None:
                ref = np.zeros(nominal.n_joints)
            d = np.where(ok, np.linalg.norm(res.q[i] - ref, axis=1), np.inf)
            picks = [int(np.argmin(d))]
        else:
            b = branches.index(branch)
            if not ok[b]:
                rows.append({"line": int(targets.line[i]), "branch": branch, "q": None,
                             "ok": False, "reason": f"branch {branch}: {res.reason(i, b)}"})
                continue
            picks = [b]
        for b in picks:
            q = res.q[i, b]
            rows.append({"line": int(targets.line[i]), "branch": branches[b], "q": q, "ok": True,
                         "reason": "", "error_mm": float(res.position_error[i, b]),
                         "error_deg": float(np.degrees(res.rotation_error[i, b]))})
        prev = rows[-1]["q"]
    if mode == "cartesian":
        good = [r for r in rows if r["ok"]]
        if good:
            T_out = chain.tool_pose(np.array([r["q"] for r in good]))
            for r, T in zip(good, T_out):
                r["T_out"] = T
    return {"rows": rows, "mode": mode, "branch": branch}


def _reach_gap(chain: Chain, T_target, p_file, seeds: int = 8) -> float:
    """How far [mm] the tool origin of `T_target` lies outside the reachable workspace.

    The smallest distance from the target position to the tool origin over
    the joint space (least squares on the position alone, from a few seeds
    inside the joint limits): 0 for a position the arm reaches in some
    orientation.
    """
    from scipy.optimize import least_squares

    lim = chain.model.limits
    rng = np.random.default_rng(0)
    target = np.asarray(T_target)[:3, 3]
    best = np.inf
    for q0 in rng.uniform(lim[:, 0], lim[:, 1], (seeds, chain.model.n_joints)):
        sol = least_squares(lambda q: chain.tool_pose(q[None, :], p_file)[0, :3, 3] - target,
                            q0, bounds=(lim[:, 0], lim[:, 1]), xtol=1e-10)
        best = min(best, float(np.linalg.norm(sol.fun)))
    return best


def joint_offsets_only(nominal: RobotModel, calibrated: RobotModel, n_poses: int = 2000,
                       seed: int = 0, covariance: dict | None = None) -> dict:
    """The joint-zero offsets that best reproduce the calibrated model on their own, and
    which of them the data determine.

    Least squares over random configurations inside the joint limits: the
    nominal model with ``theta_i + delta_i`` against the calibrated model's
    tool position. Each offset's std is that of the least-squares fit (its
    residual, the model mismatch, against the offset's leverage on the tool)
    and, with `covariance` (the result's), the calibration's own uncertainty
    carried through the fit, both of the linear fit at the nominal. An offset
    within 2 std of 0 there, or one the data fix no better than the model's
    own range of a zero offset (its bound on ``theta_i``: 2 std wider than it,
    or a value beyond it), is not determined (a joint that barely moves the
    tool: a ball on the Panda's flange and its joint 7): it is left at 0, and
    the others are fitted again without it.

    Parameters
    ----------
    covariance : dict, optional
        ``{names, matrix}`` of a :class:`~symcal.fit.result.Result` [mm, deg].

    Returns
    -------
    dict
        ``offsets_deg`` ``{theta_i: delta}`` (0 where not determined), ``std_deg``
        ``{theta_i: std}``, ``fitted_deg`` (every offset's linear fit at the nominal),
        ``undetermined`` (names), and the tool-position error over the
        configurations [mm]: ``nominal_mean_mm, nominal_max_mm`` (no correction),
        ``offsets_mean_mm, offsets_max_mm`` (the determined offsets alone), and 0
        for the full model by construction.
    """
    rng = np.random.default_rng(seed)
    q = rng.uniform(nominal.limits[:, 0], nominal.limits[:, 1], (n_poses, nominal.n_joints))
    nominal = nominal.with_term_structure(calibrated)
    chain = Chain(nominal)
    target = chain.tool_pose(q, calibrated.nominal_vector())[:, :3, 3]
    names = [f"theta{i}" for i in range(1, nominal.n_joints + 1)]
    idx = [nominal.index(n) for n in names]
    # Judged on the linear fit at the nominal (offsets are small): along a direction the
    # tool barely sees, the nonlinear fit runs anywhere (-314 deg on the Panda's joint 7).
    first, std = _offsets_fit(chain, nominal, q, target, idx, covariance, calibrated, steps=1)
    width = np.array([np.abs(nominal.bound_overrides.get(n, (0.0, nominal.default_bounds[1])))
                      .max() for n in names])  # the model's range of a zero offset [deg]
    keep = (np.abs(first) > 2 * std) & (2 * std < width) & (np.abs(first) <= width)
    delta = np.zeros(len(idx))
    if keep.any():
        delta[keep] = _offsets_fit(chain, nominal, q, target, list(np.array(idx)[keep]),
                                   None, calibrated)[0]
    e0 = np.linalg.norm(_offset_error(chain, nominal, q, target, idx, 0 * delta), axis=1)
    e1 = np.linalg.norm(_offset_error(chain, nominal, q, target, idx, delta), axis=1)
    return {"offsets_deg": dict(zip(names, map(float, delta))),
            "std_deg": dict(zip(names, map(float, std))),
            "fitted_deg": dict(zip(names, map(float, first))),
            "undetermined": [n for n, k in zip(names, keep) if not k],
            "nominal_mean_mm": float(e0.mean()), "nominal_max_mm": float(e0.max()),
            "offsets_mean_mm": float(e1.mean()), "offsets_max_mm": float(e1.max()),
            "n_poses": n_poses}


def _offset_error(chain, nominal, q, target, idx, delta) -> np.ndarray:
    p = nominal.nominal_vector()
    p[idx] += delta
    return chain.tool_pose(q, p)[:, :3, 3] - target


def _offsets_fit(chain, nominal, q, target, idx, covariance, calibrated, steps=20):
    """``(offsets [deg], std [deg])`` of the offsets `idx` alone: `steps` Gauss-Newton steps
    from 0 (one: the linear fit), the std at the last step's Jacobian."""
    delta = np.zeros(len(idx))
    for _ in range(steps):  # Gauss-Newton: the tool moves smoothly with the offsets
        p = nominal.nominal_vector()
        p[idx] += delta
        J = chain.tool_position_jacobian(q, p)[:, :, idx].reshape(-1, len(idx)) * np.pi / 180
        r = _offset_error(chain, nominal, q, target, idx, delta).ravel()
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        if steps > 1:  # at most 10 deg a step
            step *= min(1.0, 10.0 / max(1e-300, np.max(np.abs(step))))
        delta = delta + step
        if np.max(np.abs(step)) < 1e-10:
            break
    r = _offset_error(chain, nominal, q, target, idx, delta).ravel()
    N_inv = np.linalg.pinv(J.T @ J)
    cov = N_inv * (r @ r) / max(1, len(r) - len(idx))
    names = list((covariance or {}).get("names") or [])
    C = np.array(covariance["matrix"], float) if names else None
    if names and np.all(np.isfinite(C)):
        cols = [nominal.parameter_names.index(n) for n in names]
        unit = np.where([nominal.is_angle(n) for n in names], np.pi / 180.0, 1.0)
        Jp = chain.tool_position_jacobian(q, calibrated.nominal_vector())[:, :, cols]
        A = N_inv @ J.T @ (Jp * unit).reshape(-1, len(cols))
        cov = cov + A @ C @ A.T
    lever = np.linalg.norm(J, axis=0)  # an offset that does not move the tool: no std at all
    return delta, np.where(lever > 1e-9 * lever.max(), np.sqrt(np.clip(np.diag(cov), 0.0, None)),
                           np.inf)
