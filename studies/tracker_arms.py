"""Tracker calibration of every shared robot and three public arms, the truth by yourdfpy.

For each URDF (the four MUKCa descriptions, and ABB's IRB 140, KUKA's KR 16-2
and the Puma 560 from the ``rtbdata`` package's public descriptions, and the
IRB 140 on a 2 m linear rail, a prismatic joint written into its URDF; or
only the ``--urdf PATH@BASE:TIP`` given, e.g. TIAGo's torso lift and arm from
example-robot-data): the URDF perturbed in every moving joint's origin
(0.3 mm, 0.05 deg per coordinate), the rows measured by yourdfpy's FK on it
(noise 0.02 mm + 5 ppm; a prismatic joint in metres), a 2-target nest, one
station and then two (the tracker moved), 60 poses per station and 30 more
held out. symcal fits the URDF's imported model (every candidate parameter,
less what the stations and targets absorb and what the training rows' own
analysis finds redundant: :func:`tracker_identified`); the figures are the
largest |identified - true| / std over the parameters and the held-out rms
over the truth's own, per seed, on two kinds of held-out rows:

- ``held-out``: 30 more poses per training station (its frame as fitted);
- ``session``: a session no fit has seen, 30 poses from a station placed
  anew, evaluated as ``symcal evaluate`` does it (the new station's frame
  fitted to its own rows by Kabsch, for the calibration and the truth alike).

Beside each measured ratio, what statistics alone expect of it: a
least-squares fit of ``p`` unknowns (its rank: the arm's identified
parameters, 6 per station, 3 per position target or 6 per pose target) on
``N`` scalar residuals (3 a position row, 6 a pose row) predicts new rows
with the rms ``sigma sqrt(1 + p / N)`` against the truth's ``sigma`` (for the
position part of pose rows, approximately); and the test rows' own standard error of
the ratio, about ``1 / sqrt(2 N_test)`` (``N_test`` their coordinates). A
measured ratio within a few standard errors of the expected one is chance,
not the model.

Then the built-in TX60 and TX60 on a rail (``tx60_rail``, a prismatic joint),
the truth by symcal's plain-numpy reference FK, in five set-ups (position or
pose targets, 1 or 2 targets, 1 or 2 stations), ``--model-seeds`` seeds each.

    python studies/tracker_arms.py [--seeds 3] [--model-seeds 12] [--out paper_figures]
        [--urdf PATH@BASE:TIP[,PATH@BASE:TIP ...]]
"""

from __future__ import annotations

import json
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import parse  # noqa: E402


def _shared() -> Path:
    from symcal.cli.demo import data_path
    from symcal.errors import InputError

    try:
        return data_path("mukca") / "urdf"
    except InputError:
        return Path("/nonexistent")


SHARED = _shared()


def arms(work) -> list:
    """``(name, urdf, tip, base)`` of every arm found (`work`: where the rail's URDF goes)."""
    out = [(p.stem, p, "ball_link", None) for p in sorted(SHARED.glob("*.urdf"))]
    try:
        import rtbdata
        root = Path(rtbdata.__file__).parent / "xacro"
        irb = root / "abb_irb140_description/urdf/irb140.urdf"
        out += [("abb_irb140", irb, "tool0", None),
                ("kuka_kr16_2", root / "kuka_description/kuka_kr16/urdf/kr16_2.urdf", "tool0",
                 None),
                ("puma560", root / "unimation_puma560_description/urdf/puma560_robot.urdf",
                 "link7", None)]
        if irb.is_file():
            out.append(("irb140_on_rail", on_a_rail(irb, work / "irb140_rail.urdf"), "tool0",
                        None))
    except ImportError:
        pass
    return [a for a in out if a[1].is_file()]


#: A 2 m linear rail under a URDF's root link ``base_link``: a prismatic joint along x,
#: its origin and the carriage's mount off the axes.
RAIL = ('<link name="world"/><link name="carriage"/><joint name="rail_joint" type="prismatic">'
        '<parent link="world"/><child link="carriage"/><origin xyz="0.2 -0.1 0.3" '
        'rpy="0.01 0 0.3"/><axis xyz="1 0 0"/><limit lower="0" upper="2.0" effort="1" '
        'velocity="1"/></joint><joint name="mount" type="fixed"><parent link="carriage"/>'
        '<child link="base_link"/><origin xyz="0 0 0.05" rpy="0 0 1.2"/></joint>')


def on_a_rail(path, out) -> Path:
    """The URDF `path` (root link ``base_link``) on a linear rail, written to `out`."""
    text = Path(path).read_text()
    k = text.index('<link name="base_link"')
    Path(out).write_text(text[:k] + RAIL + text[k:])
    return Path(out)


def urdf_specs(spec: str) -> list:
    """``--urdf PATH@BASE:TIP[,...]`` as ``(name, urdf, tip, base)`` (BASE may be empty:
    the root)."""
    out = []
    for item in filter(None, spec.split(",")):
        path, _, ends = item.rpartition("@")
        base, _, tip = ends.partition(":")
        if not path or not tip:
            raise SystemExit(f"--urdf {item!r}: expected PATH@BASE:TIP")
        out.append((Path(path).stem, Path(path), tip, base or None))
    return out


def perturbed(path, out, rng, mm=0.3, deg=0.05):
    """`path` with every moving joint's origin perturbed (a prismatic joint's too: its
    axis turns with it)."""
    tree = ET.parse(path)
    for j in tree.getroot().iter("joint"):
        o = j.find("origin")
        if j.get("type") not in ("revolute", "continuous", "prismatic") or o is None:
            continue
        for key, sd in (("xyz", mm * 1e-3), ("rpy", np.radians(deg))):
            v = np.array([float(x) for x in o.get(key, "0 0 0").split()]) + rng.normal(0, sd, 3)
            o.set(key, " ".join(repr(float(x)) for x in v))
    tree.write(out)
    return out


def expected_ratio(n_unknowns: int, n_residuals: int) -> float:
    """What a least-squares fit of `n_unknowns` on `n_residuals` scalar residuals predicts
    new rows with, over the truth's own rms: ``sqrt(1 + p / N)``."""
    return float(np.sqrt(1.0 + n_unknowns / n_residuals))


def ratio_se(n_test_coordinates: int) -> float:
    """The standard error of an rms ratio measured on `n_test_coordinates` scalar residuals
    (an rms of N Gaussian terms has a relative sd of ``1 / sqrt(2 N)``)."""
    return float(1.0 / np.sqrt(2.0 * n_test_coordinates))


def unknowns(result, n_st: int, n_tg: int, pose: bool = False) -> int:
    """The fit's rank: the arm's identified parameters and the nuisance unknowns."""
    return len(result.parameters) + 6 * n_st + (6 if pose else 3) * n_tg


def _session(nominal, bad, tip, base, offsets, n_st, rng, poses=30):
    """A session no fit has seen: `poses` poses measured from a station placed anew."""
    from dataclasses import replace

    from symcal.robots.urdf import urdf_fk
    from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                    tracker_campaign_from_flanges)

    q = random_joint_angles(nominal, poses, rng)
    c = tracker_campaign_from_flanges(q, urdf_fk(bad, tip, q, base), place_stations(1, 2500.0, rng),
                                      offsets, TrackerSettings(), rng,
                                      station_of=np.zeros(poses, int))
    name = f"S{n_st + 1}"
    return replace(c, group=np.array([name + g[2:] for g in c.group]))


def tracker_identified(model, campaign):
    """`model` identifying the base parameters of its tracker rows (the stations and targets
    eliminated; ``symcal analyze`` chooses them so), numerically: a parameter that the rows
    cannot tell from the others there (TIAGo's ``theta2``: its arm turns about an axis
    parallel to the torso's lift, which the station's frame absorbs) is left out."""
    from symcal.analysis.identifiability import analyze_campaign

    a = analyze_campaign(model, campaign)
    return model if a["rank"] == a["n_parameters"] else \
        model.with_identified(a["base_parameters"]["base"])


def one(urdf, tip, n_st, seed, work, base=None) -> dict:
    from symcal.fit.tracker import TrackerIdentification
    from symcal.kinematics.chain import Chain
    from symcal.robots.urdf import model_from_urdf, urdf_fk
    from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                    target_nest, tracker_campaign_from_flanges)
    from symcal.use.tracker_eval import evaluate_tracker, tracker_position_errors

    rng = np.random.default_rng(seed)
    bad = perturbed(urdf, work / f"{urdf.stem}_{seed}.urdf", rng)
    nominal, _ = model_from_urdf(urdf, tip, base)
    true, _ = model_from_urdf(bad, tip, base)
    per = 90
    q = random_joint_angles(nominal, per * n_st, rng)
    T_tip = urdf_fk(bad, tip, q, base)
    stations, offsets = place_stations(n_st, 2500.0, rng), target_nest(2, rng)
    c = tracker_campaign_from_flanges(q, T_tip, stations, offsets, TrackerSettings(), rng,
                                      station_of=np.repeat(np.arange(n_st), per))
    train = (np.arange(c.n_rows) // 2) % per < 60
    nominal = tracker_identified(nominal, c.subset(np.flatnonzero(train)))
    r = TrackerIdentification(nominal, c.subset(np.flatnonzero(train))).solve()
    z = []
    for n, e in r.parameters.items():
        d = e["identified"] - true.value(n)
        d = (d + 180.0) % 360.0 - 180.0 if nominal.is_angle(n) else d
        z.append(abs(d) / e["std"] if e["std"] else np.inf)
    held = c.subset(np.flatnonzero(~train))
    fitted = nominal.with_deviations(r.deviations())
    fit = tracker_position_errors(fitted, r.instruments, held)
    F = np.linalg.inv(Chain(true).flange_pose(q[:1])[0]) @ T_tip[0]  # tip in the MDH flange
    truth = {"stations": {f"S{k + 1}": {"rotation": R, "translation_mm": t}
                          for k, (R, t) in enumerate(stations)},
             "targets": {f"T{j + 1}": {"offset_mm": F[:3, :3] @ o + F[:3, 3]}
                         for j, o in enumerate(offsets)}}
    own = tracker_position_errors(true, truth, held)
    session = _session(nominal, bad, tip, base, offsets, n_st, rng)
    s_fit = evaluate_tracker(fitted, r.instruments, session)["rms_mm"]
    s_own = evaluate_tracker(true, truth, session)["rms_mm"]
    p, N = unknowns(r, n_st, 2), 3 * int(train.sum())
    return {"verdict": r.verdict, "parameters": len(r.parameters), "unknowns": p,
            "residuals": N, "prismatic": sum(nominal.prismatic),
            "max_z": float(max(z)), "held_out_ratio": float(np.sqrt(np.mean(fit ** 2)
                                                                     / np.mean(own ** 2))),
            "expected_ratio": expected_ratio(p, N), "held_out_se": ratio_se(3 * held.n_rows),
            "session_ratio": float(s_fit / s_own), "session_se": ratio_se(3 * session.n_rows)}


SETUPS = (("tracker", 1, 1), ("tracker", 1, 2), ("tracker", 2, 2), ("tracker_pose", 1, 1),
          ("tracker_pose", 2, 2))


def one_model(name, kind, n_st, n_tg, seed) -> dict:
    """A built-in model, the truth by the numpy reference FK (mm for a prismatic joint)."""
    from symcal.fit.tracker import TrackerIdentification
    from symcal.kinematics.chain import params_to_internal
    from symcal.kinematics.model_toml import load_model
    from symcal.kinematics.reference import fk_numpy
    from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                    target_nest, tracker_campaign_from_flanges)
    from symcal.sim.truth import random_deviations
    from symcal.use.tracker_eval import tracker_position_errors

    m = load_model(name)
    true = m.with_deviations(random_deviations(m, np.random.default_rng(1000 + seed)))
    p = params_to_internal(true.nominal_vector(), m.n_joints + 1)
    pr = np.array(m.prismatic)
    rng = np.random.default_rng(seed)
    per = 90
    q = random_joint_angles(m, per * n_st, rng)
    T = np.asarray(m.base) @ fk_numpy(np.where(pr, q, np.radians(q)), p, tool=False,
                                      prismatic=pr)
    st, off = place_stations(n_st, 2500.0, rng), target_nest(n_tg, rng)
    orient = [np.linalg.qr(rng.normal(size=(3, 3)))[0] * np.sign(rng.normal()) for _ in off]
    orient = [o * np.linalg.det(o) for o in orient] if kind == "tracker_pose" else None
    c = tracker_campaign_from_flanges(q, T, st, off, TrackerSettings(kind=kind), rng, orient,
                                      np.repeat(np.arange(n_st), per))
    train = (np.arange(c.n_rows) // n_tg) % per < 60
    r = TrackerIdentification(m, c.subset(np.flatnonzero(train))).solve()
    z = max(abs(e["identified"] - true.value(n)) / e["std"] for n, e in r.parameters.items())
    held = c.subset(np.flatnonzero(~train))
    fit = tracker_position_errors(m.with_deviations(r.deviations()), r.instruments, held)
    truth = {"stations": {f"S{k + 1}": {"rotation": R, "translation_mm": t}
                          for k, (R, t) in enumerate(st)},
             "targets": {f"T{j + 1}": {"offset_mm": o} for j, o in enumerate(off)}}
    own = tracker_position_errors(true, truth, held)
    pose = kind == "tracker_pose"  # 6 residuals a row: position and orientation
    p, N = unknowns(r, n_st, n_tg, pose), (6 if pose else 3) * int(train.sum())
    return {"verdict": r.verdict, "parameters": len(r.parameters), "max_z": float(z),
            "held_out_ratio": float(np.sqrt(np.mean(fit ** 2) / np.mean(own ** 2))),
            "unknowns": p, "residuals": N, "expected_ratio": expected_ratio(p, N),
            "held_out_se": ratio_se(3 * held.n_rows)}


def _figures(res, key="held_out_ratio", se="held_out_se") -> str:
    """``mean (min-max) expected +- se_mean``: a ratio's mean over the runs, what the
    statistics expect, and the standard error of that mean."""
    hs = np.array([x[key] for x in res])
    exp = np.mean([x["expected_ratio"] for x in res])
    se_mean = np.mean([x[se] for x in res]) / np.sqrt(len(res))
    return f"{hs.mean():.3f} ({hs.min():.3f}-{hs.max():.3f}) {exp:.3f}+-{se_mean:.3f}"


def models_table(seeds, seed0) -> list:
    rows = []
    print(f"\n{'model':<12}{'kind':>14}{'st x tg':>9}{'verdicts':>14}{'max |z|':>9}"
          f"{'runs |z|>3':>11}  held-out / truth: mean (range) expected+-se")
    for name in ("tx60", "tx60_rail"):
        for kind, n_st, n_tg in SETUPS:
            res = [one_model(name, kind, n_st, n_tg, seed0 + s) for s in range(seeds)]
            rows.append({"model": name, "kind": kind, "stations": n_st, "targets": n_tg,
                         "runs": res})
            zs = [x["max_z"] for x in res]
            print(f"{name:<12}{kind:>14}{f'{n_st} x {n_tg}':>9}"
                  f"{', '.join(sorted({x['verdict'] for x in res})):>14}{max(zs):>9.2f}"
                  f"{sum(z > 3 for z in zs):>11}  {_figures(res)}", flush=True)
    return rows


def main(argv=None):
    args = parse(__doc__, argv, seeds=(int, 3, "seeds per arm and station count"),
                 model_seeds=(int, 12, "seeds per built-in model set-up (0: none)"),
                 urdf=(str, "", "only these arms: PATH@BASE:TIP[,PATH@BASE:TIP...]"))
    work = Path(tempfile.mkdtemp(prefix="tracker_arms_"))
    rows = []
    print(f"{'arm':<18}{'st':>3}{'params':>7}{'p/N':>9}{'verdicts':>12}{'max |z|':>8}"
          f"  held-out / truth: mean (range) expected+-se  |  session / truth: mean (range)")
    for name, urdf, tip, base in (urdf_specs(args.urdf) if args.urdf else arms(work)):
        for n_st in (1, 2):
            res = [one(urdf, tip, n_st, args.seed + s, work, base) for s in range(args.seeds)]
            row = {"arm": name, "urdf": str(urdf), "base": base, "tip": tip, "stations": n_st,
                   "runs": res}
            rows.append(row)
            verdicts = sorted({x["verdict"] for x in res})
            zs = [x["max_z"] for x in res]
            p_n = f"{res[0]['unknowns']}/{res[0]['residuals']}"
            print(f"{name:<18}{n_st:>3}{res[0]['parameters']:>7}"
                  f"{p_n:>9}"
                  f"{', '.join(verdicts):>12}{max(zs):>8.2f}  {_figures(res)}  |  "
                  f"{_figures(res, 'session_ratio', 'session_se')}", flush=True)
    models = models_table(args.model_seeds, args.seed) if args.model_seeds else []
    stem = "tracker_arms" + ("_urdf" if args.urdf else "")
    out = Path(args.out) / f"{stem}.json"
    out.write_text(json.dumps({"seeds": args.seeds, "seed": args.seed, "rows": rows,
                               "model_seeds": args.model_seeds, "models": models}, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
