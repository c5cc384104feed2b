"""Synthetic campaigns with known truth (the paper's Sec. 3.6 simulation measurement).

A true robot is the nominal model plus deviations. For each sphere, the camera
looks at it from varied tilt, azimuth and roll at the chosen stand-offs; each
camera pose is reached by inverse kinematics on the *true* parameters, and the
sphere centre is then measured in the true camera frame with Gaussian
centring noise. Distance pairs place the sphere at two points a gauge length
apart, seen with the same camera orientation, the line between them
perpendicular to the optical axis (Sec. 3.4).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..measurements.campaign import Campaign
from ..kinematics.chain import Chain
from ..errors import InputError
from ..kinematics.ik import IK, _wrap_deg
from ..kinematics.frames import camera_frames_looking_at
from ..kinematics.model import RobotModel
from .truth import Truth, paper_deviations

__all__ = ["SimulationSettings", "simulate_campaign", "add_noise", "measure_in_camera",
           "measurements_for_plan"]


@dataclass(frozen=True)
class SimulationSettings:
    """How a synthetic campaign is drawn.

    Attributes
    ----------
    n_spheres : int
        Number of sphere positions (point-constraint groups ``S1..``).
    poses_per_sphere : int
        Point rows per sphere.
    standoffs : tuple of float, [mm]
        Camera-to-sphere distances, used in turn (the paper's two focal lengths).
    sigma : float, [mm]
        Standard deviation of the centring noise on x and y.
    sigma_z : float, [mm]
        Standard deviation of the noise on z (the stand-off measurement).
    n_pairs : int
        Distance pairs (groups ``D1..``).
    gauge_range : tuple of float, [mm]
        Gauge lengths are drawn uniformly from this range.
    max_tilt : float, [deg]
        Largest angle between the optical axis and the downward vertical.
    sphere_box : tuple of 3 (low, high) pairs, [mm]
        Region of the base frame where spheres and distance starts are drawn.
    min_sphere_spacing : float, [mm]
    q_home : tuple of float, [deg]
        With ``branches="home"``, the reachable IK branch closest to this pose
        is used.
    branches : {"random", "home"}
        ``"random"`` draws each pose's branch among the reachable ones, so the
        campaign sees the robot in several joint configurations (shoulder,
        elbow, wrist), as the paper's verification does.
    seed : int
    spheres : tuple of (x, y, z), [mm]
        Given sphere centres (then ``n_spheres`` is ignored): the random
        views of a known cell, e.g. the baseline a pose plan is compared with.
    """

    n_spheres: int = 4
    poses_per_sphere: int = 50
    standoffs: tuple = (150.0, 200.0)
    sigma: float = 0.02
    sigma_z: float = 0.05
    n_pairs: int = 10
    gauge_range: tuple = (80.0, 440.0)
    max_tilt: float = 40.0
    sphere_box: tuple = ((300.0, 550.0), (-350.0, 350.0), (-350.0, -50.0))
    min_sphere_spacing: float = 150.0
    q_home: tuple = (0.0, 30.0, 100.0, 0.0, 50.0, 0.0)
    branches: str = "random"
    seed: int = 0
    spheres: tuple = ()

    def check(self):
        for name in ("n_spheres", "poses_per_sphere", "n_pairs"):
            if getattr(self, name) < 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.n_spheres > 0 and self.poses_per_sphere < 3:
            raise InputError("poses_per_sphere must be >= 3 (3 unknowns per sphere)")
        if not self.standoffs or any(h <= 0 for h in self.standoffs):
            raise InputError(f"standoffs must be positive, got {self.standoffs}")
        if self.sigma < 0 or self.sigma_z < 0:
            raise InputError("sigma and sigma_z must be >= 0")
        lo, hi = self.gauge_range
        if not 0 < lo <= hi:
            raise InputError(f"gauge_range must be 0 < low <= high, got {self.gauge_range}")
        if self.branches not in ("random", "home"):
            raise InputError(f"branches must be 'random' or 'home', got {self.branches!r}")
        if self.n_spheres + self.n_pairs == 0:
            raise InputError("nothing to simulate: no spheres and no distance pairs")


class _Sampler:
    def __init__(self, model, p_true, settings: SimulationSettings, rng):
        self.model, self.s, self.rng = model, settings, rng
        self.chain = Chain(model)
        self.ik = IK(self.chain)
        self.p_true = p_true

    def reach_pairs(self, T1, T2):
        """q [deg] reaching T1[i] and T2[i] in one common branch (NaN where none does)."""
        m = len(T1)
        res = self.ik.solve(np.concatenate([T1, T2]), self.p_true, frame="tool",
                            q_ref_deg=self.s.q_home)
        both = res.ok[:m] & res.ok[m:]
        if self.s.branches == "home":
            home = np.asarray(self.s.q_home)
            d = (np.linalg.norm(res.q[:m] - home, axis=2) + np.linalg.norm(res.q[m:] - home, axis=2))
        else:
            d = self.rng.uniform(0, 1, both.shape)
        d = np.where(both, d, np.inf)
        best = np.argmin(d, axis=1)
        found = np.isfinite(d[np.arange(m), best])
        q1 = np.where(found[:, None], res.q[np.arange(m), best], np.nan)
        q2 = np.where(found[:, None], res.q[m + np.arange(m), best], np.nan)
        return q1, q2

    def reach(self, T):
        """q [deg] (m, n) reaching the tool frames T on the true robot, NaN if none.

        One branch is drawn per target (or the one nearest ``q_home``) and only
        that branch is refined.
        """
        home = np.asarray(self.s.q_home)

        def pick(q_nominal, usable):
            if self.s.branches == "home":
                d = np.linalg.norm(_wrap_deg(q_nominal - home), axis=2)
            else:
                d = self.rng.uniform(0, 1, usable.shape)
            d = np.where(usable, d, np.inf)
            best = np.argmin(d, axis=1)
            return np.where(np.isfinite(d[np.arange(len(d)), best]), best, -1)

        q, _ = self.ik.solve_chosen(T, pick, self.p_true, frame="tool", q_ref_deg=self.s.q_home)
        return q

    def orientations(self, m, max_tilt):
        tilt = np.degrees(np.arccos(1 - self.rng.uniform(0, 1, m) * (1 - np.cos(np.radians(max_tilt)))))
        az = self.rng.uniform(0, 360, m)
        roll = self.rng.uniform(-90, 90, m)
        return tilt, az, roll

    def point_in_box(self, m):
        box = np.array(self.s.sphere_box, dtype=float)
        return self.rng.uniform(box[:, 0], box[:, 1], (m, 3))


def simulate_campaign(model: RobotModel, deviations: dict | None = None,
                      settings: SimulationSettings | None = None):
    """Draw a synthetic campaign.

    Parameters
    ----------
    model : RobotModel
        The nominal model.
    deviations : dict, optional
        ``{name: deviation}`` [mm or deg] of the true robot; the paper's
        Table 2 by default.
    settings : SimulationSettings, optional

    Returns
    -------
    campaign : Campaign
    truth : Truth
    """
    s = settings or SimulationSettings()
    s.check()
    deviations = paper_deviations() if deviations is None else dict(deviations)
    for name in deviations:
        model.index(name)
    true_model = model.with_deviations(deviations)
    p_true = true_model.nominal_vector()
    rng = np.random.default_rng(s.seed)
    sm = _Sampler(model, p_true, s, rng)
    chain = sm.chain

    rows = {"kind": [], "group": [], "q": [], "xyz": [], "length": []}
    centres = _place_spheres(sm, s)
    spheres = _sphere_rows(sm, s, centres, rows)
    _distance_rows(sm, s, rng, rows)
    kinds, groups, qs, xyz, lengths = (rows[k] for k in ("kind", "group", "q", "xyz", "length"))
    # -- measure: the sphere in the true camera frame, plus noise -----------------
    qs = np.array(qs)
    meas = measure_in_camera(chain, qs, np.array(xyz), p_true, s.sigma, s.sigma_z, rng)
    n = len(qs)
    campaign = Campaign(np.array(kinds), np.array(groups), qs, meas, np.array(lengths),
                        np.arange(2, n + 2), "<simulated>")
    campaign.validate(model.n_joints)
    truth = Truth(model.name, {k: float(v) for k, v in deviations.items()}, spheres,
                  {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(s).items()})
    return campaign, truth


def _place_spheres(sm, s) -> list:
    """Sphere positions: the given ones, or drawn in the box, reachable from most directions."""
    centres = [np.asarray(c, float) for c in s.spheres]
    n_spheres = len(centres) or s.n_spheres
    for _ in range(0 if s.spheres else 2000):
        if len(centres) == n_spheres:
            break
        c = sm.point_in_box(1)[0]
        if any(np.linalg.norm(c - o) < s.min_sphere_spacing for o in centres):
            continue
        tilt, az, roll = sm.orientations(16, s.max_tilt)
        T = camera_frames_looking_at(np.repeat(c[None], 16, 0), np.full(16, max(s.standoffs)),
                                     tilt, az, roll)
        if np.mean(np.isfinite(sm.reach(T)[:, 0])) >= 0.75:
            centres.append(c)
    if len(centres) < n_spheres:
        raise InputError(f"could place only {len(centres)} of {n_spheres} reachable spheres "
                         f"in the box {s.sphere_box}")
    return centres


def _add_row(rows, kind, group, q, xyz, length):
    rows["kind"].append(kind), rows["group"].append(group), rows["q"].append(q)
    rows["length"].append(length), rows["xyz"].append(xyz)


def _sphere_rows(sm, s, centres, rows) -> dict:
    """``poses_per_sphere`` point rows of every sphere (into `rows`); returns the spheres."""
    spheres = {}
    for k, c in enumerate(centres, start=1):
        g = f"S{k}"
        spheres[g] = c.tolist()
        got = 0
        for _ in range(50):
            need = s.poses_per_sphere - got
            if need == 0:
                break
            m = 2 * need + 4
            tilt, az, roll = sm.orientations(m, s.max_tilt)
            h = np.array([s.standoffs[(got + i) % len(s.standoffs)] for i in range(m)])
            T = camera_frames_looking_at(np.repeat(c[None], m, 0), h, tilt, az, roll)
            q = sm.reach(T)
            for i in np.flatnonzero(np.isfinite(q[:, 0]))[:need]:
                _add_row(rows, "point", g, q[i], c, np.nan)
                got += 1
        if got < s.poses_per_sphere:
            raise InputError(f"sphere {g}: only {got} of {s.poses_per_sphere} poses reachable")
    return spheres


def _distance_rows(sm, s, rng, rows) -> None:
    """``n_pairs`` distance pairs, drawn in batches (into `rows`)."""
    got = 0
    for _ in range(50):
        need = s.n_pairs - got
        if need == 0:
            break
        m = 2 * need + 8
        P1 = sm.point_in_box(m)
        tilt, az, roll = sm.orientations(m, min(s.max_tilt, 25.0))
        L = rng.uniform(*s.gauge_range, m)
        T1 = camera_frames_looking_at(P1, np.full(m, s.standoffs[0]), tilt, az, roll)
        zc = T1[:, :3, 2]
        v = rng.normal(size=(m, 3))
        v -= np.sum(v * zc, axis=1, keepdims=True) * zc
        P2 = P1 + L[:, None] * v / np.linalg.norm(v, axis=1, keepdims=True)
        T2 = T1.copy()
        T2[:, :3, 3] += P2 - P1
        q1, q2 = sm.reach_pairs(T1, T2)
        for i in np.flatnonzero(np.all(np.isfinite(q1), axis=1))[:need]:
            got += 1
            for qi, P in ((q1[i], P1[i]), (q2[i], P2[i])):
                _add_row(rows, "distance", f"D{got}", qi, P, L[i])
    if got < s.n_pairs:
        raise InputError(f"could find only {got} of {s.n_pairs} reachable distance pairs")


def measure_in_camera(chain: Chain, q_deg, P_base, p_true, sigma: float, sigma_z: float, rng):
    """Base-frame points P_base seen from the true camera frame at q_deg, plus noise.

    Returns
    -------
    ndarray, shape (n, 3), [mm]
    """
    T = chain.tool_pose(q_deg, p_true)
    meas = np.einsum("nji,nj->ni", T[:, :3, :3], np.asarray(P_base, float) - T[:, :3, 3])
    n = len(meas)
    return meas + np.column_stack([rng.normal(0, sigma, n), rng.normal(0, sigma, n),
                                   rng.normal(0, sigma_z, n)])


def measurements_for_plan(model: RobotModel, plan: Campaign, deviations: dict, sigma: float,
                          sigma_z: float, rng):
    """A point/distance plan measured on a true robot: ``(campaign, truth)``.

    The plan's poses were computed to look at the spheres on the *nominal*
    model with the camera perfectly centred, so the nominal camera frame
    places each sphere (or gauge end) at ``T_nominal(q) . xyz``. The true
    robot at the same joint angles sees it elsewhere: that, plus noise, is
    the measurement.
    """
    plan.validate(model.n_joints)
    if not np.all(np.isin(plan.kind, ("point", "distance"))):
        raise InputError(f"{plan.source}: only point and distance rows can be simulated from a plan")
    chain = Chain(model)
    T = chain.tool_pose(plan.q)
    P_base = np.einsum("nij,nj->ni", T[:, :3, :3], plan.xyz) + T[:, :3, 3]
    sph = {}
    for g in plan.sphere_groups:
        sph[g] = P_base[(plan.group == g) & (plan.kind == "point")].mean(axis=0)
        rows = (plan.group == g) & (plan.kind == "point")
        P_base[rows] = sph[g]
    p_true = model.with_deviations(deviations).nominal_vector()
    meas = measure_in_camera(chain, plan.q, P_base, p_true, sigma, sigma_z, rng)
    truth = Truth(model.name, {k: float(v) for k, v in deviations.items()},
                  {g: c.tolist() for g, c in sph.items()},
                  {"from_plan": plan.source, "sigma": sigma, "sigma_z": sigma_z})
    return plan.with_xyz(meas), truth


def contact_measurements_for_plan(model: RobotModel, plan: Campaign, deviations: dict,
                                  sigma: float, rng):
    """A contact plan (``symcal plan --kind contact``) recorded on a true robot.

    The sockets are where the plan put them (the nominal ball position of each
    socket's rows), the second socket of every spacing moved along the spacing
    to exactly its length. From each planned configuration the true robot seats
    the ball in its socket (plus Gaussian seating noise of sd `sigma` per
    coordinate): the recorded joint angles are the true robot's, found by the
    numerical IK from the planned ones. Returns ``(campaign, truth)``.
    """
    from ..kinematics.numik import NumericalIK

    plan.validate(model.n_joints)
    rows = np.flatnonzero(plan.kind == "contact")
    chain = Chain(model)
    P = chain.tool_pose(plan.q[rows])
    P = np.einsum("nij,nj->ni", P[:, :3, :3], plan.xyz[rows]) + P[:, :3, 3]
    sockets = {g: P[plan.group[rows] == g].mean(axis=0) for g in plan.contact_groups}
    for _, a, b, L in plan.spacing_pairs():
        u = sockets[b] - sockets[a]
        sockets[b] = sockets[a] + L * u / np.linalg.norm(u)
    true = Chain(model.with_deviations(deviations))
    T = np.repeat(np.eye(4)[None], len(rows), 0)
    T[:, :3, 3] = np.array([sockets[g] for g in plan.group[rows]]) + rng.normal(0, sigma,
                                                                             (len(rows), 3))
    q, ok = NumericalIK(true).refine(plan.q[rows], T)
    if not np.all(ok):
        bad = rows[~ok][0]
        raise InputError(f"{plan.source}, line {int(plan.line[bad])}: the true robot cannot seat "
                         "the ball in the socket from the planned configuration")
    Q = plan.q.copy()
    Q[rows] = q
    camp = Campaign(plan.kind, plan.group, Q, plan.xyz, plan.length, plan.line, plan.source)
    truth = Truth(model.name, {k: float(v) for k, v in deviations.items()},
                  {g: c.tolist() for g, c in sockets.items()},
                  {"from_plan": plan.source, "sigma": sigma, "kind": "contact"})
    return camp, truth


def add_noise(campaign: Campaign, sigma: float, sigma_z: float, rng) -> np.ndarray:
    """Measurements of `campaign` plus fresh Gaussian noise, shape (n_rows, 3), [mm].

    With a noise-free campaign this draws a new noisy measurement on the same
    poses (a Monte-Carlo trial).

    Parameters
    ----------
    campaign : Campaign
        The rows whose ``x, y, z`` get the noise.
    sigma, sigma_z : float, [mm]
        The sd of the lateral (x, y) and of the stand-off (z) noise.
    rng : numpy.random.Generator
        The source of the noise.
    """
    n = campaign.n_rows
    noise = np.column_stack([rng.normal(0, sigma, n), rng.normal(0, sigma, n),
                             rng.normal(0, sigma_z, n)])
    return campaign.xyz + noise
