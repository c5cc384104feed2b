"""The prior floor rule on simulated low-cost arms: held-out error against the fixed prior.

A low-cost arm: contact sigma drawn in 1-3 mm, 100 contact rows (two plates,
two sockets each, 25 rows a socket, 50 mm spacings), the truth's deviations
drawn with the imported model's own prior sds (0.4 mm, 0.25 deg; the tool's
offsets 2 mm). Each seed is fitted three ways on the same rows:

- ``fixed``: the model's own sds (``--prior fixed``);
- ``evidence, no floor``: the evidence's widths wherever they go;
- ``evidence + floor rule`` (the default): a length or angle width the
  evidence drives to its floor, or whose group the data determine less than
  one parameter of, is held at the model's own sd (``solver.prior.floor_rule``).

Scored on a noise-free held-out campaign of the truth (four new plates): the
consistency (RMS distance from the socket's mean, mm; the truth's is 0) and
the spacing error (mm).

Writes ``prior_floor.json`` and ``prior_floor.md`` into ``--out``.

    python studies/prior_floor.py [--seeds 10] [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from symcal.analysis.selection import select_identified, synthetic_contact_campaign
from symcal.fit import prior as prior_mod
from symcal.fit.identify import Identification, SolveOptions
from symcal.robots.urdf import model_from_urdf
from symcal.use.evaluate import evaluate_contacts

HERE = Path(__file__).resolve().parent
ARMS = {"Panda (shared/)": (HERE.parents[1] / "shared" / "data" / "mukca" / "urdf" /
                            "panda.urdf", "ball_link"),
        "xArm7-like (tests/data)": (HERE.parent / "tests" / "data" / "urdf" /
                                    "xarm7_like.urdf", "link7")}


def _fit(model, train, test, how):
    held = prior_mod.HELD_GROUPS
    try:
        if how == "evidence, no floor":
            prior_mod.HELD_GROUPS = ()
        opts = SolveOptions(prior="fixed") if how == "fixed" else SolveOptions()
        r = Identification(model, train).solve(opts)
    finally:
        prior_mod.HELD_GROUPS = held
    e = evaluate_contacts(model.with_deviations(r.deviations()), test)
    collapsed = sorted((r.solver.get("prior") or {}).get("collapsed") or {})
    return {"consistency_mm": e["consistency_rms_mm"], "spacing_mm": e["spacing_mean_mm"],
            "verdict": r.verdict, "collapsed": collapsed}


def run_arm(urdf, tip, seeds, seed0) -> dict:
    model, _ = select_identified(model_from_urdf(urdf, tip)[0])
    out = []
    for s in range(seed0, seed0 + seeds):
        rng = np.random.default_rng(s)
        devs = {n: rng.normal(0, model.prior.get(n, 2.0)) for n in model.identified}
        true = model.with_deviations(devs)
        sigma = float(rng.uniform(1.0, 3.0))
        train = synthetic_contact_campaign(true, n_positions=2, rows=25, seed=100 + s,
                                           sigma=sigma)
        test = synthetic_contact_campaign(true, n_positions=4, rows=20, seed=200 + s)
        row = {"seed": s, "sigma_mm": sigma}
        for how in ("fixed", "evidence, no floor", "evidence + floor rule"):
            row[how] = _fit(model, train, test, how)
        out.append(row)
        print(f"  seed {s} sigma {sigma:.2f}: " + ", ".join(
            f"{h} {row[h]['consistency_mm']:.3f}/{row[h]['spacing_mm']:.3f} {row[h]['collapsed']}"
            for h in ("fixed", "evidence, no floor", "evidence + floor rule")), flush=True)
    return out


def table(results) -> str:
    hows = ("fixed", "evidence, no floor", "evidence + floor rule")
    lines = ["| arm | fit | held-out consistency [mm] (mean ± se, 10 seeds) | spacing error [mm] "
             "| seeds with a collapsed width | verdict calibrated |", "|---|---|---|---|---|---|"]
    for arm, rows in results.items():
        for h in hows:
            c = np.array([r[h]["consistency_mm"] for r in rows])
            sp = np.array([r[h]["spacing_mm"] for r in rows])
            se = lambda v: v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else 0.0  # noqa: E731
            n_col = sum(1 for r in rows if r["evidence, no floor"]["collapsed"]) if h != "fixed" \
                else 0
            cal = sum(1 for r in rows if r[h]["verdict"] == "calibrated")
            lines.append(f"| {arm} | {h} | {c.mean():.3f} ± {se(c):.3f} | {sp.mean():.3f} ± "
                         f"{se(sp):.3f} | {n_col if h != 'fixed' else '-'} | {cal}/{len(rows)} |")
        d = np.array([r["evidence + floor rule"]["consistency_mm"] - r["fixed"]["consistency_mm"]
                      for r in rows])
        lines.append(f"| {arm} | rule - fixed, paired | {d.mean():+.3f} ± {se(d):.3f} | | | |")
    return "\n".join(lines)


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", default="")
    ap.add_argument("--out", default="paper_figures")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for arm, (urdf, tip) in ARMS.items():
        if args.only.lower() in arm.lower() and urdf.is_file():
            print(arm, flush=True)
            results[arm] = run_arm(urdf, tip, args.seeds, args.seed)
    text = table(results)
    print(text)
    (out / "prior_floor.md").write_text(text + "\n")
    (out / "prior_floor.json").write_text(json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main()
