"""Synthetic tracker campaigns with known truth: stations, a target nest, the instrument's noise.

:func:`tracker_campaign_from_flanges` measures given flange poses (from any
forward kinematics: symcal's chain, or another library's for an independent
truth); :func:`simulate_tracker_campaign` draws the poses and uses the true
model's chain.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
from ..measurements.campaign import Campaign
from ..measurements.tracker import quaternion_from_rotation
from .truth import Truth

__all__ = ["TrackerSettings", "simulate_tracker_campaign", "tracker_campaign_from_flanges",
           "random_joint_angles", "place_stations", "target_nest"]


@dataclass(frozen=True)
class TrackerSettings:
    """Settings of a simulated tracker campaign.

    Attributes
    ----------
    kind : {"tracker", "tracker_pose"}
    poses : int
        Robot poses per station; every pose measures every target.
    stations : int
        Placements of the instrument, each with its own frame.
    targets : int
        Targets on the flange (1: a single reflector; 3: a nest).
    sigma : float, [mm]
        The instrument's constant noise per coordinate.
    ppm : float, [um/m]
        Its noise proportional to the distance.
    sigma_angle : float, [deg]
        Orientation noise of a pose row about each axis.
    distance : float, [mm]
        The instrument's distance from the robot base.
    seed : int
    """

    kind: str = "tracker"
    poses: int = 60
    stations: int = 1
    targets: int = 1
    sigma: float = 0.02
    ppm: float = 5.0
    sigma_angle: float = 0.01
    distance: float = 2500.0
    seed: int = 0

    def check(self):
        if self.kind not in ("tracker", "tracker_pose"):
            raise InputError(f"kind must be tracker or tracker_pose, got {self.kind!r}")
        for name in ("poses", "stations", "targets"):
            if getattr(self, name) < 1:
                raise InputError(f"--{name} must be at least 1, got {getattr(self, name)}")
        if self.sigma < 0 or self.ppm < 0 or self.sigma_angle < 0:
            raise InputError("the noise (--sigma, --ppm, --sigma-angle) must be >= 0")


def random_joint_angles(model, n: int, rng, margin: float = 0.15) -> np.ndarray:
    """`n` joint vectors drawn uniformly inside the limits less `margin` of each range."""
    lo, hi = model.limits[:, 0], model.limits[:, 1]
    span = hi - lo
    return rng.uniform(lo + margin * span, hi - margin * span, size=(n, model.n_joints))


def _random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    from ..measurements.tracker import rotation_from_quaternion
    return rotation_from_quaternion(q / np.linalg.norm(q))


def place_stations(k: int, distance: float, rng) -> list:
    """`k` instrument frames ``(R, t)`` (instrument <- base), each `distance` [mm] from the
    base at an azimuth of its own, 500 mm up, in a random orientation."""
    out = []
    for i in range(k):
        az = 2 * np.pi * (i + rng.uniform(0.2, 0.8)) / k
        centre = np.array([distance * np.cos(az), distance * np.sin(az), 500.0])
        R = _random_rotation(rng)
        out.append((R, -R @ centre))
    return out


def target_nest(k: int, rng) -> list:
    """`k` target offsets [mm] on the flange: one generic point, or a nest on a 40 mm circle
    80 mm out, each perturbed by a millimetre."""
    if k == 1:
        return [np.array([12.0, -7.0, 95.0]) + rng.normal(0, 1, 3)]
    ang = 2 * np.pi * np.arange(k) / k
    return [np.array([40 * np.cos(a), 40 * np.sin(a), 80.0]) + rng.normal(0, 1, 3) for a in ang]


def tracker_campaign_from_flanges(q, T_flange, stations, offsets, settings: TrackerSettings,
                                  rng, orientations=None, station_of=None,
                                  source="<simulated>"):
    """Tracker rows of flange poses measured by the instrument, with its noise.

    Parameters
    ----------
    q : ndarray, shape (n_poses, n_joints), [deg or mm]
    T_flange : ndarray, shape (n_poses, 4, 4), [mm]
        The true flange poses in the robot's base frame.
    stations : list of (R, t)
    offsets : list of ndarray (3,), [mm]
        Target offsets in the flange frame.
    orientations : list of ndarray (3, 3), optional
        Pose targets' orientations on the flange (``tracker_pose``).
    station_of : ndarray of int, shape (n_poses,), optional
        The station of each pose (default: the poses split evenly).
    """
    n = len(q)
    station_of = (np.arange(n) * len(stations) // n) if station_of is None else station_of
    rows = {"kind": [], "group": [], "q": [], "xyz": [], "quat": []}
    for i in range(n):
        R, t = stations[station_of[i]]
        for j, o in enumerate(offsets):
            P = T_flange[i, :3, :3] @ o + T_flange[i, :3, 3]
            y = R @ P + t
            sd = settings.sigma + settings.ppm * 1e-6 * np.linalg.norm(y)
            rows["xyz"].append(y + rng.normal(0.0, sd, 3))
            quat = [np.nan] * 4
            if settings.kind == "tracker_pose":
                Rm = R @ T_flange[i, :3, :3] @ orientations[j]
                w = np.radians(settings.sigma_angle) * rng.normal(size=3)
                from ..measurements.tracker import rotation_from_quaternion
                dq = np.concatenate([[1.0], w / 2])
                quat = quaternion_from_rotation(Rm @ rotation_from_quaternion(dq))
            rows["quat"].append(quat)
            rows["kind"].append(settings.kind)
            rows["group"].append(f"S{station_of[i] + 1}/T{j + 1}")
            rows["q"].append(q[i])
    m = len(rows["kind"])
    return Campaign(np.array(rows["kind"]), np.array(rows["group"]), np.array(rows["q"]),
                    np.array(rows["xyz"]), np.full(m, np.nan), np.arange(2, m + 2), source,
                    None, np.array(rows["quat"]) if settings.kind == "tracker_pose" else None)


def simulate_tracker_campaign(model, deviations: dict | None, settings: TrackerSettings):
    """A tracker campaign measured on the true robot ``model.with_deviations(deviations)``.

    Returns
    -------
    campaign : Campaign
    truth : Truth
        Its ``settings`` also hold the true ``stations`` and ``targets``.
    """
    from ..kinematics.chain import Chain

    settings.check()
    rng = np.random.default_rng(settings.seed)
    true = model.with_deviations(deviations or {})
    n = settings.poses * settings.stations
    q = random_joint_angles(model, n, rng)
    T = Chain(true).flange_pose(q)
    stations = place_stations(settings.stations, settings.distance, rng)
    offsets = target_nest(settings.targets, rng)
    orient = [_random_rotation(rng) for _ in offsets] if settings.kind == "tracker_pose" else None
    campaign = tracker_campaign_from_flanges(q, T, stations, offsets, settings, rng, orient)
    truth = Truth(model.name, {k: float(v) for k, v in (deviations or {}).items()}, {}, {
        **asdict(settings),
        "stations": {f"S{k + 1}": {"rotation": R.tolist(), "translation_mm": t.tolist()}
                     for k, (R, t) in enumerate(stations)},
        "targets": {f"T{j + 1}": {"offset_mm": o.tolist(),
                                  **({"rotation": orient[j].tolist()} if orient else {})}
                    for j, o in enumerate(offsets)}})
    return campaign, truth
