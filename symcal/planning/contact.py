"""Contact planning: which configurations to record in each socket, for any revolute chain.

A *contact candidate* is one configuration that puts the ball (the model's
tool point) at a socket centre with the tool's z axis within ``max_tilt`` of
the downward socket axis, found by the numerical IK
(:class:`~symcal.kinematics.numik.SelfMotionIK`: several starts and, for a
redundant arm, steps along the self-motion; a margin from every joint limit).
The socket centres are nuisance parameters, eliminated jointly because the
spacings (``A~B:L``, rows that cost no configuration) couple them
(:func:`.blocks.contact_blocks_from_campaign`). The design is the camera
kind's: the convex relaxation with its certified bound, rounding with at
least ``min_per_socket`` rows per socket, and the exchange.

The plan's rows are the candidates' joint angles, in a smooth order socket
by socket; ``symcal simulate --from-plan`` records them on a true robot (the
ball seated in the socket from the planned configuration), ``solve`` fits
them as any contact campaign.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from . import design as D

__all__ = ["ContactSettings", "ContactPlan", "plan_contact", "contact_candidates",
           "parse_spacings", "parse_axis"]


@dataclass(frozen=True)
class ContactSettings:
    """How contact candidates are drawn and the plan is made.

    Attributes
    ----------
    candidates : int
        Candidate configurations per socket.
    max_tilt : float, [deg]
        Largest angle of the tool's z axis from the downward socket axis.
    socket_axis : tuple of 3 float
        The sockets' axis (pointing out of the socket), base frame.
    margin : float, [deg]
        Every joint stays this far inside its limits.
    min_per_socket : int
    criterion : {"ds", "a", "e"}
    random_draws : int
        Random campaigns (from the same candidates) the plan is compared with.
    seed : int
    """

    candidates: int = 500
    max_tilt: float = 30.0
    socket_axis: tuple = (0.0, 0.0, 1.0)
    margin: float = 5.0
    min_per_socket: int = 5
    criterion: str = "ds"
    random_draws: int = 20
    seed: int = 0

    def check(self):
        if self.candidates < 1:
            raise InputError(f"--candidates must be >= 1 per socket, got {self.candidates}")
        if not 0 <= self.max_tilt < 90:
            raise InputError(f"--max-tilt must be in [0, 90) deg, got {self.max_tilt}")
        if self.criterion not in ("ds", "a", "e"):
            raise InputError(f"--criterion for --kind contact: ds, a or e, got {self.criterion!r}")
        if self.min_per_socket < 2:
            raise InputError(f"--min-per-sphere must be >= 2 for sockets, got {self.min_per_socket}")


@dataclass
class ContactPlan:
    campaign: object            # contact rows in execution order, then the spacing rows
    q: np.ndarray               # (N, n) chosen configurations [deg], execution order
    group: np.ndarray           # (N,) socket index
    report: dict = field(default_factory=dict)


def parse_axis(text: str) -> tuple:
    """``"x,y,z"`` -> a unit vector."""
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise InputError(f"--socket-axis {text!r}: expected x,y,z") from None
    if v.shape != (3,) or not np.linalg.norm(v) > 0:
        raise InputError(f"--socket-axis {text!r}: expected a nonzero x,y,z")
    return tuple(v / np.linalg.norm(v))


def parse_spacings(text: str | None, sockets: dict) -> list:
    """``"A~B:50,C~D:50"`` -> ``[(a, b, L)]`` [mm], the sockets checked."""
    out = []
    for item in (text or "").split(","):
        item = item.strip()
        if not item:
            continue
        pair, sep, length = item.rpartition(":")
        a, tilde, b = pair.partition("~")
        if not sep or not tilde or not a or not b:
            raise InputError(f"--spacings {item!r}: expected A~B:LENGTH (mm)")
        try:
            L = float(length)
        except ValueError:
            raise InputError(f"--spacings {item!r}: {length!r} is not a length in mm") from None
        for s in (a, b):
            if s not in sockets:
                raise InputError(f"--spacings {item!r}: no socket {s!r} in the sockets file "
                                 f"(sockets: {', '.join(sockets)})")
        if a == b:
            raise InputError(f"--spacings {item!r}: a spacing joins two different sockets")
        if not L > 0:
            raise InputError(f"--spacings {item!r}: the length must be positive [mm]")
        if L < 1.0:
            raise InputError(f"--spacings {item!r}: {L:g} mm; spacings are in mm (metres?)")
        d = float(np.linalg.norm(np.asarray(sockets[a]) - np.asarray(sockets[b])))
        if abs(d - L) > 0.2 * L:
            raise InputError(f"--spacings {item!r}: the sockets file puts {a} and {b} "
                             f"{d:.1f} mm apart, not {L:g} mm")
        out.append((a, b, L))
    return out


def _frames(centre, axis, n, max_tilt, rng):
    """Tool frames at `centre` whose z axis is within `max_tilt` of ``-axis``."""
    from ..kinematics.frames import camera_frames_looking_at

    u = rng.random((n, 3))
    tilt = np.degrees(np.arccos(1 - u[:, 0] * (1 - np.cos(np.radians(max_tilt)))))
    T = camera_frames_looking_at(np.zeros((n, 3)), np.zeros(n), tilt, 360 * u[:, 1],
                                 360 * u[:, 2])
    # the frames are about the downward vertical: turn (0, 0, 1) onto the socket axis
    a = np.asarray(axis, float)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, a), float(z @ a)
    if np.linalg.norm(v) < 1e-12:
        R = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        R = np.eye(3) + K + K @ K / (1 + c)
    T[:, :3, :3] = R @ T[:, :3, :3]
    T[:, :3, 3] = centre
    return T


def contact_candidates(model, sockets: dict, s: ContactSettings, ik=None, progress=None):
    """``(q (n, n_joints) [deg], group (n,), counts)``: candidates of every socket.

    Raises
    ------
    InputError
        A socket no configuration reaches (named, with its centre).
    """
    from ..kinematics.chain import Chain
    from ..kinematics.numik import SelfMotionIK

    ik = ik or SelfMotionIK(Chain(model), margin=s.margin, seed=s.seed)
    rng = np.random.default_rng(s.seed)
    names = list(sockets)
    got = {k: [] for k in names}
    want = {k: s.candidates for k in names}
    for _ in range(4):  # rounds of fresh orientations for the sockets still short
        todo = [k for k in names if want[k] > 0]
        if not todo:
            break
        # about four distinct solutions per orientation: a quarter as many frames
        m = {k: max(8, -(-want[k] // 4)) for k in todo}
        T = np.concatenate([_frames(np.asarray(sockets[k], float), s.socket_axis, m[k],
                                    s.max_tilt, rng) for k in todo])
        res = ik.solve(T)  # every socket in one batch
        start = 0
        for k in todo:
            sl = slice(start, start + m[k])
            start += m[k]
            q = res.q[sl][res.ok[sl]]
            got[k].append(q)
            want[k] -= len(q)
    qs, gs, per = [], [], {}
    for g, k in enumerate(names):
        q = np.concatenate(got[k]) if got[k] else np.zeros((0, model.n_joints))
        if not len(q):
            c = sockets[k]
            raise InputError(f"socket {k} is out of reach: no configuration puts the ball at "
                             f"{', '.join(f'{x:g}' for x in c)} mm with the tool axis within "
                             f"{s.max_tilt:g} deg of the socket axis, {s.margin:g} deg inside "
                             "every joint limit")
        if len(q) > s.candidates:
            q = q[rng.choice(len(q), s.candidates, replace=False)]
        per[k] = int(len(q))
        qs.append(q), gs.append(np.full(len(q), g))
    if progress:
        progress("candidate configurations: " + ", ".join(f"{k} {v}" for k, v in per.items()))
    return np.concatenate(qs), np.concatenate(gs), {"per_socket": per}


def _campaign(model, sockets, q, group, spacings, lines=None):
    from ..measurements.campaign import Campaign

    names = list(sockets)
    n, k, nj = len(q), len(spacings), model.n_joints
    kinds = ["contact"] * n + ["spacing"] * k
    groups = [names[g] for g in group] + [f"{a}~{b}" for a, b, _ in spacings]
    Q = np.concatenate([q, np.full((k, nj), np.nan)])
    xyz = np.concatenate([np.zeros((n, 3)), np.full((k, 3), np.nan)])
    length = np.concatenate([np.full(n, np.nan), [L for _, _, L in spacings]])
    return Campaign(np.array(kinds), np.array(groups, dtype=str), Q, xyz, length,
                    np.arange(2, n + k + 2) if lines is None else lines, "<contact plan>")


def plan_contact(model, sockets: dict, spacings: list, n_rows: int,
                 settings: ContactSettings | None = None, progress=None, ik=None) -> ContactPlan:
    """Plan `n_rows` contact rows over `sockets` (``{name: (x, y, z)}`` [mm]).

    Parameters
    ----------
    model : RobotModel
    sockets : dict
        ``{name: (x, y, z)}`` socket centres in the base frame [mm].
    n_rows : int
        Contact rows to plan.
    settings : ContactSettings, optional
        How the candidates are drawn and the plan is made.
    spacings : list of (a, b, L)
        Known socket distances [mm] (at least one: contact rows alone leave the
        length scale free).
    ik : SelfMotionIK, optional
        The numerical IK the candidates are found with (built once per model).
    """
    from .baselines import design_figures

    s = settings or ContactSettings()
    s.check()
    G = len(sockets)
    if not spacings:
        raise InputError("--kind contact needs --spacings A~B:LENGTH: contact rows alone leave "
                         "the global length scale free (the paper's Fig. 8)")
    if n_rows < s.min_per_socket * G:
        raise InputError(f"--rows {n_rows} is below the minimum {s.min_per_socket * G}: "
                         f"{s.min_per_socket} rows for each of {G} sockets")
    t0 = time.perf_counter()
    timings = {}
    q, group, counts = contact_candidates(model, sockets, s, ik=ik, progress=progress)
    timings["candidates_s"] = time.perf_counter() - t0
    cand = _campaign(model, sockets, q, group, spacings)
    t = time.perf_counter()
    blk, names = D.contact_blocks_from_campaign(model, cand, prior=False)
    assert names == list(sockets)  # the candidates come socket by socket
    timings["information_s"] = time.perf_counter() - t
    n = blk.n
    if n_rows > n:
        raise InputError(f"--rows {n_rows}: only {n} candidate configurations reach the sockets "
                         "(raise --candidates or --max-tilt)")
    blk, held = _weak_held_by_prior(blk, model, n)
    _check_identifiable(blk, n)
    t = time.perf_counter()
    w, v, rinfo = D.relax(blk, n_rows, 0, s.criterion, polish=False)
    timings["relaxation_s"] = time.perf_counter() - t
    if progress:
        progress(f"relaxation ({rinfo['iterations']} Frank-Wolfe iterations): "
                 f"{timings['relaxation_s']:.1f} s")
    t = time.perf_counter()
    rules = D.Rules(min_per_group=s.min_per_socket)
    pts, prs = D.round_design(blk, w, v, n_rows, 0, rules, groups_used=np.arange(G))
    pts, prs, xinfo = D.exchange(blk, pts, prs, rules, s.criterion)
    timings["exchange_s"] = time.perf_counter() - t
    value, bound = xinfo["value"], rinfo.get("bound", np.inf)
    eff = math.exp((value - bound) / blk.p) if s.criterion == "ds" and np.isfinite(bound) else None
    fig = design_figures(blk, D.mask(n, pts), np.zeros(0), 3 * len(pts))
    report = _contact_report(model, s, n_rows, sockets, spacings, n, counts, value, rinfo,
                             bound, eff, blk.names)
    report["plan"] = fig
    if s.random_draws > 0:
        t = time.perf_counter()
        _contact_baselines(report, blk, n_rows, value, s)
        timings["baselines_s"] = time.perf_counter() - t
    gsel = blk.group[pts]
    order, motion = _execution_order(cand.q, pts, gsel, G)
    report["held_by_prior"] = held  # weak parameters no candidate sees at the nominal
    report["rows_per_socket"] = {k: int(np.sum(gsel == g)) for g, k in enumerate(sockets)}
    report["joint_motion_deg"] = float(motion)
    report["timings_s"] = {**timings, "total_s": time.perf_counter() - t0}
    names_ = list(sockets)
    grp = np.array([names_.index(str(x)) for x in cand.group[order]])
    camp = _campaign(model, sockets, cand.q[order], grp, spacings)
    return ContactPlan(camp, cand.q[order], grp, report)


def _weak_held_by_prior(blk, model, n):
    """``(blocks, held)``: at the nominal's exact geometry a *weak* parameter (kept by
    ``urdf import``: a real arm's deviations make it identifiable) is seen by no candidate.
    The solve's prior holds it, and so does the plan's criterion here: the model's prior sds
    on the parameters of the candidates' null directions only (every other parameter is
    planned for its data, as without a prior). `held`: ``{"parameters", "directions"}``."""
    from dataclasses import replace

    S_all = D.design(blk, np.ones(n), np.zeros(0)).S
    none = {"parameters": [], "directions": 0}
    if np.isfinite(D.criterion_value(S_all, "ds")) or not model.prior:
        return blk, none
    from ..fit.information import decompose, null_directions
    from .blocks import prior_precision
    from .plan import _sqrt_psd

    null = null_directions(decompose(_sqrt_psd(S_all)), blk.names)
    free = {k for d in null for k, w in d["direction"].items() if abs(w) > 0.05}
    held = [k for k in blk.names if k in free and k in model.prior]
    if not held:
        return blk, none
    P0 = np.diag(prior_precision(model, blk.names, blk.x_to_file)).copy()
    P0[[k not in held for k in blk.names]] = 0.0
    return replace(blk, prior=np.diag(P0)), {"parameters": held, "directions": len(null)}


def _check_identifiable(blk, n):
    """Refuse candidates that cannot identify every parameter, naming the free ones."""
    S_all = D.design(blk, np.ones(n), np.zeros(0)).S
    if not np.isfinite(D.criterion_value(S_all, "ds")):
        from ..fit.information import decompose, describe_null, null_directions
        from .plan import _sqrt_psd

        dec = decompose(_sqrt_psd(S_all))
        raise InputError("the candidates cannot identify every parameter of the model (rank "
                         f"{dec.rank} of {blk.p}; free: "
                         f"{describe_null(null_directions(dec, blk.names))}); mark fewer "
                         "parameters, add sockets or spacings, or widen --max-tilt")


def _contact_baselines(report, blk, n_rows, value, s):
    """Random plans of the same and of twice the rows, and the random size that matches."""
    from .choose import _equivalent_size, _random_values

    none = np.zeros(0, bool)
    rng = np.random.default_rng(s.seed + 7)
    report["random_same_rows"] = _random_values(blk, n_rows, s.random_draws, rng,
                                                s.criterion, none, 2)
    if 2 * n_rows <= blk.n:
        report["random_twice_the_rows"] = _random_values(blk, 2 * n_rows, s.random_draws,
                                                         rng, s.criterion, none, 2)
    report["equivalent_random_rows"] = _equivalent_size(blk, value, n_rows, s.random_draws,
                                                        rng, s.criterion, none, 2)


def _execution_order(q, pts, gsel, n_sockets):
    """The rows `pts` socket by socket, the nearest configuration next, and the joint
    motion [deg] of executing them in that order."""
    from .order import _path_length, order_rows

    order, pos, motion = [], None, 0.0
    for g in range(n_sockets):
        rows = pts[gsel == g]
        if not len(rows):
            continue
        r = rows[order_rows(q[rows], pos)]
        motion += _path_length(q[r] if pos is None else np.vstack([pos[None], q[r]]))
        order.append(r)
        pos = q[r[-1]]
    return np.concatenate(order), motion


def _contact_report(model, s, n_rows, sockets, spacings, n, counts, value, rinfo, bound, eff,
                    names):
    """The plan's report: what was asked, the candidates, the criterion and its bound."""
    return {"kind": "contact", "model": model.name, "criterion": s.criterion,
            "rows": int(n_rows), "sockets": {k: list(map(float, c)) for k, c in sockets.items()},
            "spacings": [[a, b, L] for a, b, L in spacings],
            "candidates": {"configurations": int(n), **counts},
            "value": float(value), "relaxed_value": float(rinfo.get("value", np.nan)),
            "bound": float(bound), "efficiency": eff, "parameters": names,
            "settings": {"max_tilt_deg": s.max_tilt, "socket_axis": list(s.socket_axis),
                         "margin_deg": s.margin, "min_per_socket": s.min_per_socket}}
