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

    python benchmarks/plan_speed.py [--repeats 3] [--views 58] [--slow-repeats 1]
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
    args = ap.parse_args()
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


if __name__ == "__main__":
    main()
