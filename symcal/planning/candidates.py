"""Candidate measurements for pose planning.

A *point candidate* is one camera view of one sphere (tilt of the optical
axis from the downward vertical, azimuth, roll about the axis, stand-off),
reached in one IK branch inside the joint limits. A *pair candidate* is a
distance pair as in the paper's Sec. 3.4: the sphere at ``P1`` and at
``P2 = P1 + L u``, with ``u`` perpendicular to the optical axis and ``L`` a
gauge length, both seen with the same camera orientation and stand-off in one
common branch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..measurements.campaign import Campaign
from ..errors import InputError
from ..kinematics.ik import BRANCHES, IK
from ..kinematics.frames import camera_frames_looking_at

__all__ = ["CandidateSettings", "Candidates", "spheres_from_csv", "sphere_grid",
           "make_candidates"]


@dataclass(frozen=True)
class CandidateSettings:
    """How candidates are generated.

    Attributes
    ----------
    views_per_sphere : int
        Camera orientations per sphere and stand-off (a Halton sequence over
        tilt, azimuth and roll; each is then reached in every usable branch).
    standoffs : tuple of float, [mm]
    max_tilt : float, [deg]
        Largest angle of the optical axis from the downward vertical.
    max_roll : float, [deg]
        Roll about the optical axis is drawn in ``[-max_roll, max_roll]``.
    z_min : float or None, [mm]
        Table plane: flange and camera origins must stay above it (base
        frame). None: the lowest sphere centre.
    min_wrist : float, [deg]
        Smallest angle between the axes of joints 4 and 6 (|q5 + theta5|,
        away from 0 and 180 deg).
    pair_views : int
        Pair starts drawn (each is reached in every common branch).
    gauges : tuple of float, [mm]
        The gauge set; pair lengths cycle through it.
    pair_box : tuple of 3 (low, high) pairs or None, [mm]
        Where pair starts are drawn; None: the spheres' bounding box, 100 mm
        wider in x and y.
    pair_max_tilt : float, [deg]
    limit_margin : float, [deg]
        Candidates keep every joint this far inside its limits (``plan --poses-out``
        uses ``--margin``; 0: the limits themselves).
    q_home : tuple of float, [deg]
        For joints whose range exceeds 360 deg, the representative nearest to
        this configuration is used.
    seed : int
    """

    views_per_sphere: int = 120
    standoffs: tuple = (150.0, 200.0)
    max_tilt: float = 40.0
    max_roll: float = 90.0
    z_min: float | None = None
    min_wrist: float = 10.0
    pair_views: int = 200
    gauges: tuple = (100.0, 200.0, 300.0, 400.0)
    pair_box: tuple | None = None
    pair_max_tilt: float = 25.0
    q_home: tuple = (0.0, 30.0, 100.0, 0.0, 50.0, 0.0)
    seed: int = 0
    limit_margin: float = 0.0

    def check(self):
        if self.views_per_sphere < 1:
            raise InputError(f"--candidates must be >= 1 view per sphere, got {self.views_per_sphere}")
        if not self.standoffs or any(not h > 0 for h in self.standoffs):
            raise InputError(f"--standoffs must be positive [mm], got {list(self.standoffs)}")
        if max(self.standoffs) < 5.0:
            raise InputError(f"--standoffs {','.join(f'{h:g}' for h in self.standoffs)}: below 5 mm; "
                             "stand-offs are in mm (metres?)")
        if not 0 <= self.max_tilt < 90:
            raise InputError(f"--max-tilt must be in [0, 90) deg, got {self.max_tilt}")
        if not self.gauges or any(not L > 0 for L in self.gauges):
            raise InputError(f"--gauges must be positive [mm], got {list(self.gauges)}")
        if not 0 <= self.min_wrist < 90:
            raise InputError(f"--min-wrist must be in [0, 90) deg, got {self.min_wrist}")


@dataclass
class Candidates:
    """Point and pair candidates with everything needed to write a plan.

    Point arrays have one entry per point candidate, pair arrays one per pair.
    """

    spheres: dict                      # {name: (3,) centre [mm]}
    group: np.ndarray                  # (n,) sphere index into `names`
    q: np.ndarray                      # (n, n_joints) [deg]
    standoff: np.ndarray               # (n,) [mm]
    view: np.ndarray                   # (n, 3) tilt, azimuth, roll [deg]
    branch: np.ndarray                 # (n,) branch label index
    pair_q1: np.ndarray                # (m, n_joints) [deg]
    pair_q2: np.ndarray
    pair_P1: np.ndarray                # (m, 3) [mm]
    pair_P2: np.ndarray
    pair_length: np.ndarray            # (m,) [mm]
    pair_standoff: np.ndarray          # (m,) [mm]
    counts: dict = field(default_factory=dict)

    @property
    def names(self) -> list:
        return list(self.spheres)

    @property
    def n_point(self) -> int:
        return len(self.group)

    @property
    def n_pair(self) -> int:
        return len(self.pair_length)

    def campaign(self, points=None, pairs=None, pair_offset: int = 0) -> Campaign:
        """The chosen candidates as campaign rows (all of them by default).

        Point rows measure ``(0, 0, stand-off)``: what a perfectly centred
        camera reads. Pair ``k`` becomes the distance group ``D{k}``.
        """
        points = np.arange(self.n_point) if points is None else np.asarray(points, int)
        pairs = np.arange(self.n_pair) if pairs is None else np.asarray(pairs, int)
        names = np.array(self.names, dtype=object)
        n, m = len(points), len(pairs)
        kinds = ["point"] * n + ["distance"] * (2 * m)
        groups = list(names[self.group[points]]) + [f"D{pair_offset + k + 1}"
                                                    for k in range(m) for _ in (0, 1)]
        q = np.concatenate([self.q[points], np.stack([self.pair_q1[pairs], self.pair_q2[pairs]],
                                                      1).reshape(-1, self.q.shape[1])])
        h = np.concatenate([self.standoff[points], np.repeat(self.pair_standoff[pairs], 2)])
        xyz = np.column_stack([np.zeros((n + 2 * m, 2)), h])
        length = np.concatenate([np.full(n, np.nan), np.repeat(self.pair_length[pairs], 2)])
        return Campaign(np.array(kinds), np.array(groups, dtype=str), q, xyz, length,
                        np.arange(2, n + 2 * m + 2), "<plan>")


def spheres_from_csv(path, what: str = "sphere") -> dict:
    """``{name: (x, y, z)}`` [mm] from a CSV with the header ``name,x,y,z``.

    `what` names the rows in the errors (``"sphere"``, or ``"socket"`` for a contact plan).
    ``symcal locate`` adds ``std_x,std_y,std_z`` [mm], each centre's std: read
    and checked (finite, not negative), not needed by the plan.
    """
    from ..measurements.campaign import CampaignError, _show
    from ..measurements.campaign_csv import _number
    from ..measurements.campaign_csv import csv_table

    line0, header, rows = csv_table(path, f"a {what}s file (name,x,y,z)")
    want = ["name", "x", "y", "z"]
    stds = ["std_x", "std_y", "std_z"]
    if [h.lower() for h in header] not in (want, want + stds):
        raise CampaignError(f"the header must be name,x,y,z (or name,x,y,z,std_x,std_y,std_z), "
                            f"got {_show(','.join(header))}", str(path), line0)
    nf = len(header)
    out = {}
    for line, fields in rows:
        if len(fields) != nf:
            raise CampaignError(f"expected {nf} fields ({','.join(header)}), got {len(fields)}",
                                str(path), line, min(len(fields), nf) + 1)
        for k in range(4, nf):
            if not _number(fields[k], str(path), line, k + 1, stds[k - 4]) >= 0:
                raise CampaignError(f"{stds[k - 4]} must not be negative", str(path), line, k + 1)
        name = fields[0].strip()
        if not name:
            raise CampaignError(f"empty {what} name", str(path), line, 1)
        if name in out:
            raise CampaignError(f"{what} {_show(name)} is listed twice", str(path), line, 1)
        out[name] = np.array([_number(fields[k], str(path), line, k + 1, want[k])
                              for k in (1, 2, 3)])
    if not out:
        raise CampaignError(f"no {what}s listed", str(path))
    if max(float(np.abs(c).max()) for c in out.values()) < 5.0:
        raise CampaignError(f"every {what} lies within 5 mm of the base origin; the coordinates "
                            "are in mm (metres?)", str(path))
    return out


def sphere_grid(spec: str) -> dict:
    """Candidate sphere positions on a table: ``"XMIN,XMAX,YMIN,YMAX,Z,STEP"`` [mm]."""
    try:
        x0, x1, y0, y1, z, step = (float(v) for v in spec.split(","))
    except ValueError:
        raise InputError(f"--sphere-grid {spec!r}: expected XMIN,XMAX,YMIN,YMAX,Z,STEP [mm]") from None
    if not step > 0 or x1 < x0 or y1 < y0:
        raise InputError(f"--sphere-grid {spec!r}: need XMIN <= XMAX, YMIN <= YMAX, STEP > 0")
    xs = np.arange(x0, x1 + 1e-9, step)
    ys = np.arange(y0, y1 + 1e-9, step)
    if len(xs) * len(ys) > 400:
        raise InputError(f"--sphere-grid {spec!r}: {len(xs) * len(ys)} positions; at most 400")
    return {f"G{i + 1}": np.array([x, y, z]) for i, (x, y) in
            enumerate((x, y) for x in xs for y in ys)}


def _halton(n: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc
    return qmc.Halton(d=3, scramble=True, seed=seed).random(n)


def _usable(ik, T, s: CandidateSettings, z_min: float, p_file=None):
    """All-branch IK of camera frames T on parameters `p_file` (nominal by default):
    q (N, B, n) and the usable mask (N, B). B is the closed form's 8 branches, or the
    numerical IK's solution slots (:class:`~symcal.kinematics.numik.SelfMotionIK`,
    self-motion included), whose joint-limit margin stands for the wrist rule."""
    model = ik.chain.model
    res = ik.solve(T, p_file, q_ref_deg=s.q_home)
    ok = res.ok.copy()
    if np.any(ok):
        q = res.q[ok]
        flange = ik.chain.flange_pose(q, p_file)[:, 2, 3]
        cam = ik.chain.tool_pose(q, p_file)[:, 2, 3]
        good = (flange >= z_min) & (cam >= z_min)
        if s.limit_margin > 0:
            lim = model.limits
            good &= np.all((q >= lim[:, 0] + s.limit_margin) & (q <= lim[:, 1] - s.limit_margin),
                           axis=1)
        if isinstance(ik, IK):  # the 6R wrist singularity: q5 + theta5 away from 0, 180
            wrist = np.abs(np.sin(np.radians(q[:, 4] + model.value("theta5"))))
            good &= wrist >= np.sin(np.radians(s.min_wrist))
        ok[ok] = good
    return res.q, ok


def make_candidates(model, spheres: dict, settings: CandidateSettings | None = None,
                    ik: IK | None = None, p_file=None) -> Candidates:
    """Point candidates for every sphere and pair candidates around them.

    Parameters
    ----------
    model : RobotModel
        The nominal model (its closed-form IK).
    spheres : dict
        ``{name: (x, y, z)}`` [mm] in the base frame.
    p_file : ndarray, optional
        Full parameter vector [mm, deg] the poses are reached on (a
        calibration); the nominal one by default.

    Raises
    ------
    InputError
        A sphere with no usable view (named), or a stand-off that no sphere
        can be seen from.
    """
    from ..kinematics.chain import Chain
    from ..kinematics.numik import ik_for

    s = settings or CandidateSettings()
    s.check()
    ik = ik or ik_for(Chain(model))
    names = list(spheres)
    C = np.array([spheres[k] for k in names], float).reshape(-1, 3)
    z_min = float(C[:, 2].min()) if s.z_min is None else float(s.z_min)
    K = s.views_per_sphere
    u = _halton(K, s.seed)
    cmax = 1 - np.cos(np.radians(s.max_tilt))
    tilt = np.degrees(np.arccos(1 - u[:, 0] * cmax))
    az = 360.0 * u[:, 1]
    roll = s.max_roll * (2 * u[:, 2] - 1)
    grp, qs, hs, views, br = [], [], [], [], []
    per_sphere = {}
    per_standoff = {h: 0 for h in s.standoffs}
    for g, c in enumerate(C):
        n_g = 0
        for h in s.standoffs:
            T = camera_frames_looking_at(np.repeat(c[None], K, 0), np.full(K, h), tilt, az, roll)
            q, ok = _usable(ik, T, s, z_min, p_file)
            i, b = np.nonzero(ok)
            grp.append(np.full(len(i), g)), qs.append(q[i, b]), hs.append(np.full(len(i), h))
            views.append(np.column_stack([tilt[i], az[i], roll[i]])), br.append(b)
            n_g += len(i)
            per_standoff[h] += len(i)
        per_sphere[names[g]] = n_g
    dead = [k for k, n in per_sphere.items() if n == 0]
    if dead:
        raise InputError(f"sphere {', '.join(dead)} {'is' if len(dead) == 1 else 'are'} out of reach: "
                         f"no camera view at stand-off {', '.join(f'{h:g}' for h in s.standoffs)} mm "
                         f"and tilt <= {s.max_tilt:g} deg is inside the joint limits, above "
                         f"z = {z_min:g} mm and away from the wrist singularity "
                         f"(centre {', '.join(f'{spheres[dead[0]][k]:g}' for k in range(3))} mm)")
    unreachable = [h for h, n in per_standoff.items() if n == 0]
    if unreachable:
        raise InputError(f"stand-off {', '.join(f'{h:g}' for h in unreachable)} mm: the model "
                         "cannot see any sphere from it (no usable view); drop it from --standoffs")
    n = model.n_joints
    pq1, pq2, P1s, P2s, Ls, phs = _pair_candidates(ik, s, C, z_min, p_file)
    empty = np.zeros((0, n))
    return Candidates(
        spheres={k: C[g] for g, k in enumerate(names)},
        group=np.concatenate(grp).astype(int), q=np.concatenate(qs),
        standoff=np.concatenate(hs), view=np.concatenate(views), branch=np.concatenate(br),
        pair_q1=np.asarray(pq1) if len(pq1) else empty,
        pair_q2=np.asarray(pq2) if len(pq2) else empty,
        pair_P1=np.asarray(P1s).reshape(-1, 3), pair_P2=np.asarray(P2s).reshape(-1, 3),
        pair_length=np.asarray(Ls, float), pair_standoff=np.asarray(phs, float),
        counts={"per_sphere": per_sphere,
                "per_standoff": {f"{h:g}": v for h, v in per_standoff.items()},
                "branches": list(getattr(ik, "labels", BRANCHES)), "z_min_mm": z_min,
                "ik": "closed form" if isinstance(ik, IK) else "numerical (self-motion sampled)"})


def _pair_candidates(ik, s, C, z_min, p_file):
    """Gauge pairs: a view of a random point and one a gauge length away across its image.

    Returns ``(q1, q2, P1, P2, lengths, standoffs)`` of the pairs reachable at both ends.
    """
    pq1, pq2, P1s, P2s, Ls, phs = [], [], [], [], [], []
    if s.pair_views > 0:
        rng = np.random.default_rng(s.seed + 1)
        if s.pair_box is None:
            lo, hi = C.min(0) - [100.0, 100.0, 0.0], C.max(0) + [100.0, 100.0, 0.0]
        else:
            box = np.asarray(s.pair_box, float)
            lo, hi = box[:, 0], box[:, 1]
        m = s.pair_views
        P1 = rng.uniform(lo, hi, (m, 3))
        up = _halton(m, s.seed + 2)
        ptilt = np.degrees(np.arccos(1 - up[:, 0] * (1 - np.cos(np.radians(s.pair_max_tilt)))))
        T1 = camera_frames_looking_at(P1, np.array([s.standoffs[k % len(s.standoffs)]
                                                    for k in range(m)]),
                                      ptilt, 360 * up[:, 1], s.max_roll * (2 * up[:, 2] - 1))
        L = np.array([s.gauges[k % len(s.gauges)] for k in range(m)], float)
        phi = rng.uniform(0, 2 * np.pi, m)
        u_dir = np.cos(phi)[:, None] * T1[:, :3, 0] + np.sin(phi)[:, None] * T1[:, :3, 1]
        T2 = T1.copy()
        T2[:, :3, 3] += L[:, None] * u_dir
        qa, oka = _usable(ik, T1, s, z_min, p_file)
        qb, okb = _usable(ik, T2, s, z_min, p_file)
        i, b = np.nonzero(oka & okb)
        pq1, pq2 = qa[i, b], qb[i, b]
        P1s, P2s, Ls = P1[i], P1[i] + L[i, None] * u_dir[i], L[i]
        phs = np.array([s.standoffs[k % len(s.standoffs)] for k in i], float)
    return pq1, pq2, P1s, P2s, Ls, phs
