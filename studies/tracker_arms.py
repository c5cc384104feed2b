"""Tracker calibration of every shared robot and three public arms, the truth by yourdfpy.

For each URDF (the four MUKCa descriptions, and ABB's IRB 140, KUKA's KR 16-2
and the Puma 560 from the ``rtbdata`` package's public descriptions): the URDF
perturbed in every revolute joint's origin (0.3 mm, 0.05 deg per
coordinate), the rows measured by yourdfpy's FK on it (noise 0.02 mm + 5 ppm),
a 2-target nest, one station and then two (the tracker moved), 60 poses per
station and 30 more held out. symcal fits the URDF's imported model (the
parameters the importer marks, less what the stations and targets absorb);
the figures are the largest |identified - true| / std over the parameters and
the held-out rms over the truth's own, per seed.

Then the built-in TX60 and TX60 on a rail (``tx60_rail``, a prismatic joint),
the truth by symcal's plain-numpy reference FK, in five set-ups (position or
pose targets, 1 or 2 targets, 1 or 2 stations), ``--model-seeds`` seeds each.

    python studies/tracker_arms.py [--seeds 3] [--model-seeds 12] [--out paper_figures]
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


def arms() -> list:
    """``(name, urdf, tip)`` of every arm found."""
    out = [(p.stem, p, "ball_link") for p in sorted(SHARED.glob("*.urdf"))]
    try:
        import rtbdata
        root = Path(rtbdata.__file__).parent / "xacro"
        out += [("abb_irb140", root / "abb_irb140_description/urdf/irb140.urdf", "tool0"),
                ("kuka_kr16_2", root / "kuka_description/kuka_kr16/urdf/kr16_2.urdf", "tool0"),
                ("puma560", root / "unimation_puma560_description/urdf/puma560_robot.urdf",
                 "link7")]
    except ImportError:
        pass
    return [a for a in out if a[1].is_file()]


def perturbed(path, out, rng, mm=0.3, deg=0.05):
    tree = ET.parse(path)
    for j in tree.getroot().iter("joint"):
        o = j.find("origin")
        if j.get("type") not in ("revolute", "continuous") or o is None:
            continue
        for key, sd in (("xyz", mm * 1e-3), ("rpy", np.radians(deg))):
            v = np.array([float(x) for x in o.get(key, "0 0 0").split()]) + rng.normal(0, sd, 3)
            o.set(key, " ".join(repr(float(x)) for x in v))
    tree.write(out)
    return out


def one(urdf, tip, n_st, seed, work) -> dict:
    from symcal.fit.tracker import TrackerIdentification
    from symcal.kinematics.chain import Chain
    from symcal.robots.urdf import model_from_urdf, urdf_fk
    from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                    target_nest, tracker_campaign_from_flanges)
    from symcal.use.tracker_eval import tracker_position_errors

    rng = np.random.default_rng(seed)
    bad = perturbed(urdf, work / f"{urdf.stem}_{seed}.urdf", rng)
    nominal, _ = model_from_urdf(urdf, tip)
    true, _ = model_from_urdf(bad, tip)
    per = 90
    q = random_joint_angles(nominal, per * n_st, rng)
    T_tip = urdf_fk(bad, tip, q)
    stations, offsets = place_stations(n_st, 2500.0, rng), target_nest(2, rng)
    c = tracker_campaign_from_flanges(q, T_tip, stations, offsets, TrackerSettings(), rng,
                                      station_of=np.repeat(np.arange(n_st), per))
    train = (np.arange(c.n_rows) // 2) % per < 60
    r = TrackerIdentification(nominal, c.subset(np.flatnonzero(train))).solve()
    z = []
    for n, e in r.parameters.items():
        d = e["identified"] - true.value(n)
        d = (d + 180.0) % 360.0 - 180.0 if nominal.is_angle(n) else d
        z.append(abs(d) / e["std"] if e["std"] else np.inf)
    held = c.subset(np.flatnonzero(~train))
    fit = tracker_position_errors(nominal.with_deviations(r.deviations()), r.instruments, held)
    F = np.linalg.inv(Chain(true).flange_pose(q[:1])[0]) @ T_tip[0]  # tip in the MDH flange
    truth = {"stations": {f"S{k + 1}": {"rotation": R, "translation_mm": t}
                          for k, (R, t) in enumerate(stations)},
             "targets": {f"T{j + 1}": {"offset_mm": F[:3, :3] @ o + F[:3, 3]}
                         for j, o in enumerate(offsets)}}
    own = tracker_position_errors(true, truth, held)
    return {"verdict": r.verdict, "parameters": len(r.parameters),
            "max_z": float(max(z)), "held_out_ratio": float(np.sqrt(np.mean(fit ** 2)
                                                                     / np.mean(own ** 2)))}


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
    return {"verdict": r.verdict, "parameters": len(r.parameters), "max_z": float(z),
            "held_out_ratio": float(np.sqrt(np.mean(fit ** 2) / np.mean(own ** 2)))}


def models_table(seeds, seed0) -> list:
    rows = []
    print(f"\n{'model':<12}{'kind':>14}{'st x tg':>9}{'verdicts':>14}{'max |z|':>9}"
          f"{'runs |z|>3':>11}{'held-out mean':>15}{'range':>15}")
    for name in ("tx60", "tx60_rail"):
        for kind, n_st, n_tg in SETUPS:
            res = [one_model(name, kind, n_st, n_tg, seed0 + s) for s in range(seeds)]
            rows.append({"model": name, "kind": kind, "stations": n_st, "targets": n_tg,
                         "runs": res})
            zs, hs = [x["max_z"] for x in res], [x["held_out_ratio"] for x in res]
            print(f"{name:<12}{kind:>14}{f'{n_st} x {n_tg}':>9}"
                  f"{', '.join(sorted({x['verdict'] for x in res})):>14}{max(zs):>9.2f}"
                  f"{sum(z > 3 for z in zs):>11}{np.mean(hs):>15.3f}"
                  f"{f'{min(hs):.3f}-{max(hs):.3f}':>15}", flush=True)
    return rows


def main(argv=None):
    args = parse(__doc__, argv, seeds=(int, 3, "seeds per arm and station count"),
                 model_seeds=(int, 12, "seeds per built-in model set-up"))
    work = Path(tempfile.mkdtemp(prefix="tracker_arms_"))
    rows = []
    print(f"{'arm':<18}{'stations':>9}{'params':>8}{'verdicts':>22}{'max |z|':>10}"
          f"{'held-out / truth':>20}")
    for name, urdf, tip in arms():
        for n_st in (1, 2):
            res = [one(urdf, tip, n_st, args.seed + s, work) for s in range(args.seeds)]
            row = {"arm": name, "stations": n_st, "runs": res}
            rows.append(row)
            verdicts = sorted({x["verdict"] for x in res})
            zs = [x["max_z"] for x in res]
            hs = [x["held_out_ratio"] for x in res]
            print(f"{name:<18}{n_st:>9}{res[0]['parameters']:>8}{', '.join(verdicts):>22}"
                  f"{max(zs):>10.2f}{min(hs):>11.3f}-{max(hs):.3f}", flush=True)
    models = models_table(args.model_seeds, args.seed)
    out = Path(args.out) / "tracker_arms.json"
    out.write_text(json.dumps({"seeds": args.seeds, "seed": args.seed, "rows": rows,
                               "model_seeds": args.model_seeds, "models": models}, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
