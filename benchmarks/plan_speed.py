"""Pose-planning speed: the whole plan from ~2,000 candidates, and the exchange with rank-2
Schur updates against the same exchange recomputing the criterion from scratch.

The setting is the paper's: TX60, 4 spheres, stand-offs 150 and 200 mm, 60
poses + 10 pairs, criterion D_s. The plan time covers candidates (IK in every
branch), information blocks, relaxation (Frank-Wolfe + cvxpy polish),
rounding and exchange; the random-campaign comparison of the report is left
out (``random_draws=0``). The goal is <= 10 s.

Baseline: the same DETMAX exchange, from the same rounded start, where every
trial design's Schur complement and log det are rebuilt from all its rows.
Both exchanges must end in the same design; the ratio is baseline / low-rank.
Medians of several runs.

Choosing from recorded rows (``plan --choose-from``): 30 of the 300 contact
rows of a simulated Panda campaign (5 plate positions, 2 sockets 50 mm apart,
30 rows each; the MUKCa nominal URDF), criterion ``task``, goal <= 2 s.
Baseline: greedy forward selection, every trial's criterion rebuilt from its
rows (what one writes without the relaxation and the rank-3 updates); the
ratio is baseline time / choice time, and both criterion values are printed.

    python benchmarks/plan_speed.py [--repeats 3] [--views 58] [--slow-repeats 1]
        [--only plan|choose]
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import median_time
from symcal.kinematics.model_toml import load_model
from symcal.planning import design as D
from symcal.planning.candidates import CandidateSettings
from symcal.planning.plan import PlanSettings, plan_campaign

SPHERES = {"S1": (420.0, -200.0, -200.0), "S2": (420.0, 200.0, -200.0),
           "S3": (500.0, 0.0, -100.0), "S4": (350.0, 0.0, -300.0)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--views", type=int, default=58, help="views per sphere and stand-off")
    ap.add_argument("--slow-repeats", type=int, default=1,
                    help="runs of the from-scratch exchange (about 2 min each)")
    ap.add_argument("--only", choices=("plan", "choose"))
    args = ap.parse_args()
    if args.only != "plan":
        choose_speed(args)
    if args.only == "choose":
        return
    model = load_model("tx60")
    spheres = {k: np.array(v) for k, v in SPHERES.items()}
    cs = CandidateSettings(views_per_sphere=args.views)
    st = PlanSettings(60, 10, random_draws=0)
    plan_campaign(model, spheres, st, cs)  # warm the compiled-function cache
    t_plan, plan = median_time(lambda: plan_campaign(model, spheres, st, cs), args.repeats)
    r = plan.report
    print(f"candidates: {r['candidates']['points']} views, {r['candidates']['pairs']} pairs")
    print(f"plan (60 poses + 10 pairs): median {t_plan:.2f} s over {args.repeats} runs "
          f"(goal <= 10 s); D-efficiency {r['efficiency']:.3f} against the certified bound")
    print("  stages of the last run: " + ", ".join(f"{k} {v:.2f}" for k, v in r["timings_s"].items()))
    # -- exchange: rank-2 updates against from scratch -------------------------------------
    from symcal.planning.candidates import make_candidates
    c = make_candidates(model, spheres, cs)
    blk, groups = D.blocks_from_campaign(model, c.campaign(), c.spheres)
    rules = D.Rules(min_per_group=5, standoff=c.standoff, min_per_standoff=15)
    w, v, _ = D.relax(blk, 60, 10, polish=False)
    p0, v0 = D.round_design(blk, w, v, 60, 10, rules)
    t_fast, fast = median_time(lambda: D.exchange(blk, p0, v0, rules), args.repeats)
    t_slow, slow = median_time(lambda: D.exchange_from_scratch(blk, p0, v0, rules),
                               args.slow_repeats)
    same = list(fast[0]) == list(slow[0]) and list(fast[1]) == list(slow[1])
    print(f"exchange ({fast[2]['swaps']} swaps, {fast[2]['evaluations']} trial evaluations): "
          f"rank-2 updates {t_fast:.3f} s (median of {args.repeats}), from scratch {t_slow:.2f} s "
          f"({args.slow_repeats} run{'s' if args.slow_repeats > 1 else ''}): "
          f"{t_slow / t_fast:.0f}x; same design: {same}")


def _greedy_from_scratch(blk, k, criterion):
    """The baseline: add the row that improves the criterion most, recomputing it from the
    selected rows for every trial (a tiny ridge keeps the first, singular, steps finite)."""
    sel = np.zeros(blk.n, bool)
    ridge = 1e-9 * np.trace(D.design(blk, np.ones(blk.n), np.zeros(blk.m)).S) * np.eye(blk.p)
    for _ in range(k):
        best, best_v = -1, -np.inf
        for i in np.flatnonzero(~sel):
            sel[i] = True
            v = D.criterion_value(D.design(blk, sel * 1.0, np.zeros(blk.m)).S + ridge,
                                  criterion, blk.Q)
            sel[i] = False
            if v > best_v:
                best, best_v = i, v
        sel[best] = True
    return np.flatnonzero(sel), best_v


def choose_speed(args):
    from pathlib import Path

    from symcal.analysis.selection import select_identified, synthetic_contact_campaign
    from symcal.planning.choose import choose_rows
    from symcal.robots.urdf import model_from_urdf

    urdf = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca" / "urdf" / "panda.urdf"
    if not urdf.is_file():
        print(f"choose: skipped ({urdf} not present)")
        return
    model, _ = select_identified(model_from_urdf(urdf, "ball_link")[0])
    camp = synthetic_contact_campaign(model, n_positions=5, rows=30, seed=0, sigma=0.05)
    n = int(np.sum(camp.kind == "contact"))
    choose_rows(model, camp, 30, random_draws=0)  # warm
    t_choose, ch = median_time(lambda: choose_rows(model, camp, 30, random_draws=0),
                               args.repeats)
    blk, _ = D.contact_blocks_from_campaign(model, camp)
    blk.Q = (D.design(blk, np.ones(blk.n), np.zeros(0)).S - blk.prior) / blk.n
    t_base, (_, v_base) = median_time(lambda: _greedy_from_scratch(blk, 30, "task"),
                                      args.slow_repeats)
    r = ch.report
    print(f"choose 30 of {n} recorded contact rows (Panda, {blk.p} parameters, criterion task): "
          f"median {t_choose:.2f} s over {args.repeats} runs (goal <= 2 s); "
          f"stages of the last: " + ", ".join(f"{k} {v:.2f}" for k, v in r["timings_s"].items()))
    print(f"  greedy from scratch: {t_base:.2f} s ({args.slow_repeats} run"
          f"{'s' if args.slow_repeats > 1 else ''}): {t_base / t_choose:.1f}x; criterion "
          f"{r['value']:.4f} (choice) vs {v_base:.4f} (greedy); relaxed bound {r['bound']:.4f}")


if __name__ == "__main__":
    main()
