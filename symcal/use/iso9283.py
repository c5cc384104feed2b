"""Performance figures under their ISO 9283 names, from attained positions.

ISO 9283:1998, *Manipulating industrial robots - Performance criteria and
related test methods*. Each figure below is the standard's formula, with the
clause it comes from; positions in mm, in one fixed frame.

- Pose accuracy (7.2.1): ``AP_P = |P_bar - P_c|``, the distance from the
  commanded position ``P_c`` to the barycentre ``P_bar`` of the positions
  attained over the ``n`` cycles. Needs the attained positions in the frame of
  the command (the robot's base frame).
- Pose repeatability (7.2.2): ``RP_l = l_bar + 3 S_l`` with ``l_j = |P_j -
  P_bar|``, ``l_bar`` their mean and ``S_l = sqrt(sum (l_j - l_bar)^2 / (n -
  1))``. Any fixed frame; at least two cycles.
- Multi-directional pose accuracy variation (7.2.3): ``vAP_P = max_{h,k}
  |P_bar_h - P_bar_k|``, the largest distance between the barycentres reached
  along different approach paths ``h, k``. symcal's configuration test
  reaches one pose in several IK branches: each branch is an approach path.
- Distance accuracy (7.5.1): ``AD_P = D_bar - D_c``, the mean attained
  distance between two poses over the cycles minus the commanded distance.
- Distance repeatability (7.5.2): ``RD = +-3 S_D``, ``S_D = sqrt(sum (D_j -
  D_bar)^2 / (n - 1))``; reported as the half-width ``3 S_D``. At least two
  cycles.

A figure the data do not support (one cycle for a repeatability) is None.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["pose_accuracy", "pose_repeatability", "multi_directional_variation",
           "distance_accuracy", "distance_repeatability", "summarise", "gauge_figures",
           "configuration_figures"]


def _points(attained) -> np.ndarray:
    P = np.asarray(attained, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) == 0:
        raise ValueError(f"attained positions must be (n >= 1, 3) [mm], got shape {P.shape}")
    return P


def pose_accuracy(commanded, attained) -> float:
    """``AP_P`` [mm] (ISO 9283, 7.2.1): commanded position (3,), attained positions (n, 3)."""
    P = _points(attained)
    return float(np.linalg.norm(P.mean(axis=0) - np.asarray(commanded, dtype=float)))


def pose_repeatability(attained) -> float | None:
    """``RP_l = l_bar + 3 S_l`` [mm] (ISO 9283, 7.2.2); None for fewer than two cycles."""
    P = _points(attained)
    if len(P) < 2:
        return None
    l = np.linalg.norm(P - P.mean(axis=0), axis=1)
    return float(l.mean() + 3.0 * np.std(l, ddof=1))


def multi_directional_variation(attained_per_path) -> float | None:
    """``vAP_P`` [mm] (ISO 9283, 7.2.3): one (n_h, 3) array per approach path; None for one."""
    bary = [_points(P).mean(axis=0) for P in attained_per_path]
    if len(bary) < 2:
        return None
    return float(max(np.linalg.norm(a - b) for a, b in itertools.combinations(bary, 2)))


def distance_accuracy(commanded_mm: float, attained_mm) -> float:
    """``AD_P = D_bar - D_c`` [mm] (ISO 9283, 7.5.1), signed."""
    D = np.atleast_1d(np.asarray(attained_mm, dtype=float))
    return float(D.mean() - float(commanded_mm))


def distance_repeatability(attained_mm) -> float | None:
    """``RD = 3 S_D`` [mm] (ISO 9283, 7.5.2, the half-width of ``+-3 S_D``); None below two
    cycles."""
    D = np.atleast_1d(np.asarray(attained_mm, dtype=float))
    if len(D) < 2:
        return None
    return float(3.0 * np.std(D, ddof=1))


def summarise(values) -> dict:
    """``{"mean", "max", "n"}`` of the figures that exist (``max`` of the absolute values)."""
    v = np.array([x for x in values if x is not None], dtype=float)
    if not v.size:
        return {"mean": None, "max": None, "n": 0}
    return {"mean": float(np.mean(np.abs(v))), "max": float(np.max(np.abs(v))), "n": int(v.size)}


def gauge_figures(commanded_mm, attained_mm_per_move) -> dict:
    """AD and RD of every gauge move, and their summaries.

    Parameters
    ----------
    commanded_mm : sequence of float
        The commanded length of each move.
    attained_mm_per_move : sequence of sequences
        The attained lengths of each move, one per cycle.
    """
    ad = [distance_accuracy(c, D) for c, D in zip(commanded_mm, attained_mm_per_move)]
    rd = [distance_repeatability(D) for D in attained_mm_per_move]
    cycles = [len(np.atleast_1d(D)) for D in attained_mm_per_move]
    return {"AD_mm": ad, "RD_mm": rd, "AD": summarise(ad), "RD": summarise(rd),
            "cycles": int(min(cycles)) if cycles else 0}


def configuration_figures(poses, commanded=None) -> dict:
    """vAP, RP and (with `commanded`) AP of every pose of the configuration test.

    Parameters
    ----------
    poses : list of list of ndarray
        Per pose, per approach path (IK branch), the (n_cycles, 3) attained positions [mm].
    commanded : list of (3,) or None
        The commanded position of each pose, in the frame of the attained ones.
        Without it (a reading in an arbitrary fixed frame) AP is not defined.
    """
    vap = [multi_directional_variation(paths) for paths in poses]
    rp = [max((r for r in map(pose_repeatability, paths) if r is not None), default=None)
          for paths in poses]
    ap = ([pose_accuracy(c, np.vstack(paths)) for c, paths in zip(commanded, poses)]
          if commanded is not None else [])
    out = {"vAP_mm": vap, "RP_mm": rp, "vAP": summarise(vap), "RP": summarise(rp)}
    if commanded is not None:
        out["AP_mm"], out["AP"] = ap, summarise(ap)
    return out
