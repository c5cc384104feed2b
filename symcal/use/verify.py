"""The paper's verification protocols (Sec. 5, Figs. 13 and 14), in simulation.

Both protocols *command* the robot with the model under test (inverse
kinematics on its parameters) and *execute* the joint angles on the true
robot (forward kinematics on the true parameters). The tool point is the
tool (camera) frame origin.

- Gauge moves: from a start point to an end point a gauge length away (80 to
  440 mm), keeping the tool orientation; the error is the difference between
  the executed and the commanded distance.
- Configuration scatter: one tool pose reached in every IK branch the model
  under test finds; the figure is the mean distance of the executed points
  from their centroid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..kinematics.chain import Chain
from ..kinematics.ik import IK
from ..kinematics.model import RobotModel
from ..kinematics.frames import camera_frames_looking_at
from .iso9283 import configuration_figures, gauge_figures

__all__ = ["VerifySettings", "gauge_moves", "configuration_scatter", "verify_parameters",
           "plan_gauge_moves", "plan_configurations", "gauge_statistics",
           "configuration_statistics", "reachable_box"]


@dataclass(frozen=True)
class VerifySettings:
    """Settings of the verification protocols.

    Attributes
    ----------
    n_moves : int
        Number of gauge moves.
    gauge_range : tuple of float, [mm]
    n_poses : int
        Number of tool poses for the configuration test.
    box : tuple of 3 (low, high) pairs, [mm], or None
        Where start points and test poses are drawn (base frame). The default
        is the paper's TX60 cell; None: :func:`reachable_box` of the model
        (the middle half of where its tool reaches with the test's tilt).
    max_tilt : float, [deg]
        Largest angle of the tool z axis from the downward vertical.
    q_home : tuple of float, [deg]
        Gauge moves use the IK branch closest to this pose (for an arm with
        another joint count, the middle of its joint ranges).
    seed : int
    """

    n_moves: int = 50
    gauge_range: tuple = (80.0, 440.0)
    n_poses: int = 10
    box: tuple = ((300.0, 500.0), (-250.0, 250.0), (-250.0, 0.0))
    max_tilt: float = 20.0
    q_home: tuple = (0.0, 30.0, 100.0, 0.0, 50.0, 0.0)
    seed: int = 12345

    def __post_init__(self):
        for name in ("n_moves", "n_poses"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} {getattr(self, name)}: must be 1 or more")


def _box_text(box) -> str:
    return ", ".join(f"{a:g}..{b:g}" for a, b in np.asarray(box, float)) + " mm"


def _frames(rng, points, max_tilt):
    m = len(points)
    tilt = rng.uniform(0, max_tilt, m)
    az = rng.uniform(0, 360, m)
    roll = rng.uniform(-90, 90, m)
    # The tool frame origin is the commanded point: zero stand-off.
    return camera_frames_looking_at(points, np.zeros(m), tilt, az, roll)


def _closest_branch(res, q_home):
    d = np.where(res.ok, np.linalg.norm(res.q - np.asarray(q_home), axis=2), np.inf)
    best = np.argmin(d, axis=1)
    idx = np.arange(res.q.shape[0])
    return res.q[idx, best], np.isfinite(d[idx, best])


def _ik_for(model, ik):
    """The given IK, or the closed form where the model has its geometry, else the
    numerical IK (:class:`~symcal.kinematics.numik.SelfMotionIK`: its solutions spread over
    the self-motion of a redundant arm, so the configuration test does too)."""
    from ..kinematics.numik import ik_for

    if ik is not None:
        return ik.chain, ik
    chain = Chain(model)
    return chain, ik_for(chain)


def _home(model, s):
    q = np.asarray(s.q_home, float)
    return q if len(q) == model.n_joints else model.limits.mean(axis=1)


def reachable_box(model, max_tilt: float = 20.0, samples: int = 4000, seed: int = 0):
    """The middle half (quartiles per axis) of the tool positions of random configurations
    inside the joint limits whose tool z axis is within `max_tilt` of the downward
    vertical: where the verification moves of an arm nobody chose a box for go."""
    rng = np.random.default_rng(seed)
    lim = model.limits
    T = Chain(model).tool_pose(rng.uniform(lim[:, 0], lim[:, 1], (samples, model.n_joints)))
    down = -T[:, 2, 2] >= np.cos(np.radians(max_tilt))
    P = T[down, :3, 3] if down.sum() >= 50 else T[:, :3, 3]
    lo, hi = np.quantile(P, 0.25, axis=0), np.quantile(P, 0.75, axis=0)
    return tuple((float(a), float(b)) for a, b in zip(lo, hi))


def _box(model, s):
    return np.array(reachable_box(model, s.max_tilt) if s.box is None else s.box, dtype=float)


def plan_gauge_moves(model: RobotModel, p_test, settings: VerifySettings | None = None,
                     ik: IK | None = None) -> dict:
    """The gauge moves, commanded with `p_test`: start and end frames and joint angles.

    Returns
    -------
    dict
        ``Ta, Tb`` (n, 4, 4) target frames [mm], ``qa, qb`` (n, n_joints) [deg],
        ``lengths_mm`` (n,).
    """
    s = settings or VerifySettings()
    rng = np.random.default_rng(s.seed)
    chain, ik = _ik_for(model, ik)
    box = _box(model, s)
    home = _home(model, s)
    out = {"Ta": [], "Tb": [], "qa": [], "qb": [], "lengths_mm": []}
    for _ in range(20):
        need = s.n_moves - len(out["lengths_mm"])
        if need <= 0:
            break
        m = 2 * need
        A = rng.uniform(box[:, 0], box[:, 1], (m, 3))
        phi = rng.uniform(0, 2 * np.pi, m)
        L = rng.uniform(*s.gauge_range, m)
        B = A + L[:, None] * np.column_stack([np.cos(phi), np.sin(phi), np.zeros(m)])
        Ta = _frames(rng, A, s.max_tilt)
        Tb = Ta.copy()
        Tb[:, :3, 3] = B
        qa, oka = _closest_branch(ik.solve(Ta, p_test, q_ref_deg=home), home)
        qb, okb = _closest_branch(ik.solve(Tb, p_test, q_ref_deg=home), home)
        ok = np.flatnonzero(oka & okb)[:need]
        for key, v in (("Ta", Ta), ("Tb", Tb), ("qa", qa), ("qb", qb), ("lengths_mm", L)):
            out[key] += list(v[ok])
    if not out["lengths_mm"]:
        raise InputError(f"box {_box_text(box)}: no gauge move of {s.gauge_range[0]:g}-"
                         f"{s.gauge_range[1]:g} mm from it is within the reach of {model.name} "
                         f"(the IK found none in {40 * s.n_moves} tries): a box inside the "
                         "arm's workspace, in mm (or auto)")
    return {k: np.array(v) for k, v in out.items()}


def gauge_statistics(executed_mm, lengths_mm) -> dict:
    """``mean_mm, max_mm, n, errors_mm, lengths_mm`` from executed and commanded lengths."""
    e = np.asarray(executed_mm, float) - np.asarray(lengths_mm, float)
    return {"mean_mm": float(np.mean(np.abs(e))), "max_mm": float(np.max(np.abs(e))),
            "n": int(len(e)), "errors_mm": e.tolist(), "lengths_mm": list(map(float, lengths_mm))}


def gauge_moves(model: RobotModel, p_test, p_true, settings: VerifySettings | None = None,
                ik: IK | None = None):
    """Distance errors of gauge moves commanded with `p_test`, executed on `p_true`.

    Parameters
    ----------
    p_test, p_true : ndarray, shape (5 (n_joints + 1),), [mm, deg]

    Returns
    -------
    dict
        ``mean_mm, max_mm, n`` and ``errors_mm`` (signed, executed minus commanded), and
        ``iso9283``: distance accuracy AD per move (one cycle, so no RD), see
        :mod:`symcal.use.iso9283`.
    """
    chain, ik = _ik_for(model, ik)
    plan = plan_gauge_moves(model, p_test, settings, ik)
    Pa = chain.tool_pose(plan["qa"], p_true)[:, :3, 3]
    Pb = chain.tool_pose(plan["qb"], p_true)[:, :3, 3]
    executed = np.linalg.norm(Pa - Pb, axis=1)
    out = gauge_statistics(executed, plan["lengths_mm"])
    out["iso9283"] = gauge_figures(plan["lengths_mm"], executed[:, None])  # one cycle
    return out


def plan_configurations(model: RobotModel, p_test, settings: VerifySettings | None = None,
                        ik: IK | None = None) -> list:
    """The configuration test, commanded with `p_test`: per tool pose, every branch.

    Returns
    -------
    list of dict
        ``{"T": (4, 4) target [mm], "q": (k, n_joints) [deg], "branches": [labels]}``.
    """
    s = settings or VerifySettings()
    rng = np.random.default_rng(s.seed + 1)
    _, ik = _ik_for(model, ik)
    box = _box(model, s)
    poses = []
    for _ in range(50):
        if len(poses) >= s.n_poses:
            break
        m = 4 * s.n_poses
        T = _frames(rng, rng.uniform(box[:, 0], box[:, 1], (m, 3)), s.max_tilt)
        res = ik.solve(T, p_test)
        for i in range(m):
            if len(poses) >= s.n_poses:
                break
            ok = res.ok[i]
            if ok.sum() < 2:
                continue
            poses.append({"T": T[i], "q": res.q[i][ok],
                          "branches": [res.labels[k] for k in np.flatnonzero(ok)]})
    if not poses:
        raise InputError(f"box {_box_text(box)}: {model.name} reaches no pose in it in two or "
                         "more IK branches (the configuration test needs them): a box inside "
                         "the arm's workspace, in mm (or auto)")
    return poses


def configuration_statistics(points_per_pose, branches=None) -> dict:
    """``mean_mm, max_mm, n_poses, per_pose_mm``: mean distance of the executed points of
    each pose from their centroid, then the mean and max over poses."""
    v = np.array([float(np.mean(np.linalg.norm(P - P.mean(axis=0), axis=1)))
                  for P in map(np.asarray, points_per_pose)])
    return {"mean_mm": float(np.mean(v)), "max_mm": float(np.max(v)), "n_poses": len(v),
            "branches": branches or [], "per_pose_mm": v.tolist()}


def configuration_scatter(model: RobotModel, p_test, p_true,
                          settings: VerifySettings | None = None, ik: IK | None = None):
    """Scatter of one tool pose reached in every branch (the paper's Fig. 14).

    Returns
    -------
    dict
        ``mean_mm`` (mean over poses of the mean distance from the centroid),
        ``max_mm``, ``n_poses``, ``branches`` (per pose) and ``per_pose_mm``; ``iso9283``:
        vAP (the branches as approach paths) and AP per pose.
    """
    chain, ik = _ik_for(model, ik)
    poses = plan_configurations(model, p_test, settings, ik)
    points = [chain.tool_pose(p["q"], p_true)[:, :3, 3] for p in poses]
    out = configuration_statistics(points, [p["branches"] for p in poses])
    # each branch an approach path of one cycle; simulated positions are in the base frame
    out["iso9283"] = configuration_figures([[P[k:k + 1] for k in range(len(P))] for P in points],
                                           [p["T"][:3, 3] for p in poses])
    return out


def verify_parameters(model: RobotModel, p_test, p_true, settings: VerifySettings | None = None,
                      ik: IK | None = None):
    """Both protocols for one parameter vector; see :func:`gauge_moves`.

    Pass `ik` (built once for `model`) to reuse it across calls.

    Parameters
    ----------
    model : RobotModel
        The robot.
    p_test : ndarray, shape (n_joints + 1, 5), [mm, deg]
        The parameters the controller uses (nominal: before; calibrated: after).
    p_true : ndarray, shape (n_joints + 1, 5), [mm, deg]
        The robot's true parameters.
    settings : VerifySettings, optional
        The protocols' settings.

    Returns
    -------
    dict
        The gauge-move and configuration-scatter figures [mm].
    """
    _, ik = _ik_for(model, ik)
    return {"gauge": gauge_moves(model, p_test, p_true, settings, ik),
            "configuration": configuration_scatter(model, p_test, p_true, settings, ik)}
