"""The identified set chosen for the real arm: held-out consistency on arms of exactly special
nominal geometry, with data made by another engine.

For every arm (a URDF nobody here wrote, or the xArm7-like arm of the tests):

1. a ball is put 50 mm off the flange *on the last joint's axis* (the nominal's
   worst case: the last joint does not move it);
2. the truth: every joint origin of the chain perturbed **in the URDF itself**
   (xyz by 0.4 mm, rpy by 0.08 deg, Gaussian per coordinate), the ball's too;
3. the data: three socket pairs 50 mm apart, for each socket configurations
   found by a numerical IK (Levenberg-Marquardt, ``scipy.linalg``) on **yourdfpy's
   FK of the perturbed URDF** (never symcal's chain), the ball at the socket
   plus 0.015 mm of seating noise per coordinate;
4. symcal imports the *nominal* URDF (``select_identified``: the generic set,
   and the nominal-only set of the previous release for comparison), fits the
   default solve on 70% of every socket, and is scored on the other 30%:
   the held-out consistency (RMS distance of the ball from its socket's mean,
   mm) of symcal, of the truth (yourdfpy on the perturbed URDF: the noise
   floor) and of the nominal.

Writes ``generic_selection.json`` and ``generic_selection.md`` into ``--out``.

    python studies/generic_selection.py [--seed 0] [--splits 3] [--rows 30] [--out paper_figures]
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from symcal.analysis.selection import select_identified
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.chain import Chain
from symcal.measurements.campaign import Campaign
from symcal.robots.urdf import model_from_urdf
from symcal.use.evaluate import split_campaign

HERE = Path(__file__).resolve().parent
TESTS_URDF = HERE.parent / "tests" / "data" / "urdf"
SHARED_URDF = HERE.parents[1] / "shared" / "data" / "mukca" / "urdf"
BALL = "probe_ball"


def rtb_urdf(rel: str) -> Path | None:
    """A URDF of the ``rtb-data`` package (None when it is not installed)."""
    try:
        import rtbdata
    except ImportError:
        return None
    p = Path(os.path.dirname(rtbdata.__file__)) / "xacro" / rel
    return p if p.is_file() else None


def arms() -> list:
    """``(label, urdf, flange link)`` of the arms of the table (those present)."""
    out = [("xArm7-like (tests/data)", TESTS_URDF / "xarm7_like.urdf", "link7"),
           ("KUKA KR16 (rtb-data)", rtb_urdf("kuka_description/kuka_kr16/urdf/kr16_2.urdf"),
            None),
           ("ABB IRB140 (rtb-data)", rtb_urdf("abb_irb140_description/urdf/irb140.urdf"), None),
           ("Puma 560 (rtb-data)",
            rtb_urdf("unimation_puma560_description/urdf/puma560_robot.urdf"), None),
           ("Lynxmotion AL5D (rtb-data)",
            rtb_urdf("lynxmotion_al5d_description/urdf/al5d_robot.urdf"), None),
           ("Franka Panda (shared/)", SHARED_URDF / "panda.urdf", "panda_link7")]
    return [a for a in out if a[1] is not None and a[1].is_file()]


# -- the truth: the URDF itself perturbed -----------------------------------------------------
def _chain_joints(root, tip):
    """The joint elements from the root to `tip` (``<robot>``'s own children only)."""
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    out, link = [], tip
    while link in by_child:
        out.append(by_child[link])
        link = by_child[link].find("parent").get("link")
    return out[::-1]


def _last_revolute_child(root):
    joints = [j for j in root.findall("joint") if j.get("type") in ("revolute", "continuous")]
    parents = {j.find("parent").get("link") for j in joints}
    leaves = [j for j in joints if j.find("child").get("link") not in parents]
    return leaves[0].find("child").get("link")


def _num(v) -> str:
    return repr(float(v))


def _vec(el, key, default="0 0 0"):
    return np.array([float(v) for v in (el.get(key) or default).split()])


def arm_urdfs(urdf: Path, flange: str | None, out: Path, seed: int, xyz_mm: float = 0.4,
              rpy_deg: float = 0.08, ball_mm: float = 50.0):
    """Write the nominal (with the ball) and the perturbed truth URDFs into `out`.

    The ball sits `ball_mm` along the last revolute joint's axis from the flange
    link's origin. Returns ``(nominal_path, truth_path, chain_joint_names)``.
    """
    rng = np.random.default_rng(seed)
    paths = []
    for perturbed in (False, True):
        tree = ET.parse(urdf)
        root = tree.getroot()
        tip = flange or _last_revolute_child(root)
        chain = _chain_joints(root, tip)
        revolute = [j for j in chain if j.get("type") in ("revolute", "continuous")]
        axis_el = revolute[-1].find("axis")
        axis = _vec(axis_el, "xyz", "1 0 0") if axis_el is not None else np.array([1.0, 0, 0])
        ET.SubElement(root, "link", name=BALL)
        j = ET.SubElement(root, "joint", name=f"{BALL}_joint", type="fixed")
        ET.SubElement(j, "parent", link=tip)
        ET.SubElement(j, "child", link=BALL)
        xyz = axis / np.linalg.norm(axis) * ball_mm / 1000.0
        ET.SubElement(j, "origin", xyz=" ".join(map(_num, xyz)), rpy="0 0 0")
        if perturbed:
            for el in chain + [j]:
                o = el.find("origin")
                if o is None:
                    o = ET.SubElement(el, "origin")
                o.set("xyz", " ".join(map(_num, _vec(o, "xyz") + rng.normal(0, xyz_mm / 1e3, 3))))
                o.set("rpy", " ".join(map(_num, _vec(o, "rpy")
                                          + np.radians(rng.normal(0, rpy_deg, 3)))))
        p = out / f"{urdf.stem}_{'truth' if perturbed else 'nominal'}.urdf"
        tree.write(p)
        paths.append(p)
    return paths[0], paths[1], [j.get("name") for j in revolute]


class YourdfpyFK:
    """The ball centre [mm] of a URDF by yourdfpy's own forward kinematics."""

    def __init__(self, path, joints, base):
        import yourdfpy

        self.urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
        self.joints, self.base = joints, base

    def __call__(self, q_rad):
        self.urdf.update_cfg(dict(zip(self.joints, q_rad)))
        return np.array(self.urdf.get_transform(BALL, self.base))[:3, 3] * 1000.0


def numerical_ik(fk, target, q, lo, hi, tol=1e-6, iterations=40):
    """Joint angles [rad] within [lo, hi] that put `fk(q)` [mm] at `target` (to `tol` mm),
    or None: Levenberg-Marquardt on a forward-difference Jacobian of `fk`, the step
    solved with ``scipy.linalg.lstsq`` (an IK that knows nothing of symcal's chain)."""
    from scipy.linalg import lstsq

    r = fk(q) - target
    lam = 1e-3
    for _ in range(iterations):
        if np.linalg.norm(r) < tol:
            return q
        h = 1e-7
        J = np.column_stack([(fk(q + h * e) - target - r) / h for e in np.eye(len(q))])
        A = np.vstack([J, np.sqrt(lam) * np.eye(len(q))])
        dq = lstsq(A, np.concatenate([-r, np.zeros(len(q))]))[0]
        q_new = np.clip(q + dq, lo, hi)
        r_new = fk(q_new) - target
        if np.linalg.norm(r_new) < np.linalg.norm(r):
            q, r, lam = q_new, r_new, max(lam / 10, 1e-12)
        else:
            lam *= 10
    return q if np.linalg.norm(r) < tol else None


def independent_campaign(truth_fk, limits_deg, seed, n_pairs=3, rows=30, spacing=50.0,
                         noise=0.015):
    """Contact + spacing rows of the truth by a numerical IK on yourdfpy's FK (scipy).

    Returns ``(campaign, ball_positions_mm)``; the ball positions are the truth's own.
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.radians(limits_deg[:, 0]), np.radians(limits_deg[:, 1])
    n = len(lo)
    kinds, groups, qs, lengths = [], [], [], []
    made = 0
    for _ in range(40 * n_pairs):
        if made == n_pairs:
            break
        q0 = rng.uniform(0.8 * lo, 0.8 * hi)
        c0 = truth_fk(q0)
        u = rng.normal(size=3)
        u[2] = 0.0
        sockets = []
        for c in (c0, c0 + spacing * u / np.linalg.norm(u)):
            got = []
            for _ in range(3 * rows):
                if len(got) == rows:
                    break
                target = c + rng.normal(0, noise, 3)
                seed_q = np.clip(q0 + np.radians(rng.normal(0, 30.0, n)), lo, hi)
                q = numerical_ik(truth_fk, target, seed_q, lo, hi)
                if q is not None:
                    got.append(np.degrees(q))
            if len(got) < rows:
                break
            sockets.append(got)
        if len(sockets) < 2:
            continue
        made += 1
        for h, q in enumerate(sockets):
            for qi in q:
                kinds.append("contact"), groups.append(f"P{made}/{h}"), qs.append(qi)
                lengths.append(np.nan)
        kinds.append("spacing"), groups.append(f"P{made}/0~P{made}/1")
        qs.append(np.full(n, np.nan)), lengths.append(spacing)
    if made < n_pairs:
        raise RuntimeError("the numerical IK found too few configurations")
    m = len(kinds)
    xyz = np.where(np.array(kinds)[:, None] == "spacing", np.nan, 0.0) * np.ones((m, 3))
    return Campaign(np.array(kinds), np.array(groups), np.array(qs), xyz, np.array(lengths),
                    np.arange(2, m + 2), "<independent truth>").validate(n)


def consistency(points, groups) -> float:
    """RMS distance [mm] of `points` (n, 3) from their group's mean."""
    sq = [np.sum((points[groups == g] - points[groups == g].mean(0)) ** 2, axis=1)
          for g in np.unique(groups)]
    return float(np.sqrt(np.concatenate(sq).mean()))


def score_arm(urdf, flange, workdir: Path, seed=0, splits=3, rows=30) -> dict:
    """Held-out consistency of symcal (generic and nominal-only selection), truth and nominal."""
    nominal_path, truth_path, joints = arm_urdfs(urdf, flange, workdir, seed)
    full, ch = model_from_urdf(nominal_path, BALL)
    truth_fk = YourdfpyFK(truth_path, joints, ch.base)
    campaign = independent_campaign(truth_fk, full.limits, seed, rows=rows)
    generic, b = select_identified(full)
    nominal_only, _ = select_identified(full, n_generic=0)
    out = {"joints": full.n_joints, "weak": sorted(b["weak"]), "n_identified":
           len(generic.identified), "n_identified_nominal_only": len(nominal_only.identified),
           "split": []}
    for s in range(splits):
        train, test = split_campaign(campaign, 0.7, s)
        rows_t = np.flatnonzero(test.kind == "contact")
        g = test.group[rows_t]
        row = {"truth": consistency(np.array([truth_fk(np.radians(q))
                                              for q in test.q[rows_t]]), g),
               "nominal": consistency(Chain(full).tool_pose(test.q[rows_t])[:, :3, 3], g)}
        for label, m in (("symcal", generic), ("nominal_only", nominal_only)):
            r = Identification(m, train).solve(SolveOptions())
            fitted = m.with_deviations(r.deviations())
            row[label] = consistency(Chain(fitted).tool_pose(test.q[rows_t])[:, :3, 3], g)
            row[f"{label}_verdict"] = r.verdict
        out["split"].append(row)
    for k in ("truth", "nominal", "symcal", "nominal_only"):
        v = [r[k] for r in out["split"]]
        out[k] = float(np.mean(v))
        out[f"{k}_spread"] = float(np.std(v))
    out["ratio"] = out["symcal"] / out["truth"]
    out["verdicts"] = sorted({r["symcal_verdict"] for r in out["split"]})
    return out


def table(results) -> str:
    lines = ["| arm | joints | weak (kept, held by the prior) | held-out consistency symcal "
             "[mm] | truth [mm] | nominal [mm] | symcal / truth | nominal-only selection [mm] "
             "| verdicts |", "|---|---|---|---|---|---|---|---|---|"]
    for arm, r in results.items():
        lines.append(f"| {arm} | {r['joints']} | {', '.join(r['weak']) or '-'} | "
                     f"{r['symcal']:.4f} | {r['truth']:.4f} | {r['nominal']:.3f} | "
                     f"{r['ratio']:.3f} | {r['nominal_only']:.4f} | {', '.join(r['verdicts'])} |")
    return "\n".join(lines)


def main(argv=None):
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--splits", type=int, default=3)
    ap.add_argument("--rows", type=int, default=30, help="rows per socket")
    ap.add_argument("--only", default="", help="a substring of the arms to run")
    ap.add_argument("--urdf", action="append", default=[], metavar="PATH[@FLANGE]",
                    help="score this URDF instead of the built-in arms (repeatable); FLANGE is "
                    "the link the ball is fixed to (default: the last revolute joint's child)")
    ap.add_argument("--out", default="paper_figures")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        chosen = [(Path(u.split("@")[0]).stem, Path(u.split("@")[0]),
                   u.split("@")[1] if "@" in u else None) for u in args.urdf] or arms()
        for label, urdf, flange in chosen:
            if args.only.lower() not in label.lower():
                continue
            results[label] = score_arm(urdf, flange, Path(tmp), args.seed, args.splits,
                                       args.rows)
            r = results[label]
            print(f"{label}: symcal {r['symcal']:.4f} truth {r['truth']:.4f} nominal-only "
                  f"{r['nominal_only']:.4f} weak {r['weak']}", flush=True)
    text = table(results)
    print(text)
    (out / "generic_selection.md").write_text(text + "\n")
    (out / "generic_selection.json").write_text(json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main()
