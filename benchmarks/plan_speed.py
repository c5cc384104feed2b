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

Contact planning (``plan --kind contact``): 4 sockets x 500 candidate
configurations on the Panda (two pairs of sockets 50 mm apart), 40 rows,
goal <= 15 s. Baseline: the same plan with the numerical IK's residuals and
Jacobians in CasADi's SX virtual machine instead of compiled C (the same
configurations); the ratio is baseline / compiled.

    python benchmarks/plan_speed.py [--repeats 3] [--views 58] [--slow-repeats 1]
        [--only plan|choose|contact]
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
    ap.add_argument("--only", choices=("plan", "choose", "contact"))
    args = ap.parse_args()
    if args.only in (None, "contact"):
        contact_speed(args)
    if args.only in (None, "choose"):
        choose_speed(args)
    if args.only in ("choose", "contact"):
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


def _panda():
    from pathlib import Path

    from symcal.analysis.selection import select_identified
    from symcal.robots.urdf import model_from_urdf

    urdf = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca" / "urdf" / "panda.urdf"
    if not urdf.is_file():
        return None
    return select_identified(model_from_urdf(urdf, "ball_link")[0])[0]


def contact_speed(args):
    from symcal.kinematics.chain import Chain
    from symcal.kinematics.numik import NumericalIK, SelfMotionIK
    from symcal.planning.contact import ContactSettings, plan_contact

    model = _panda()
    if model is None:
        print("contact: skipped (the MUKCa Panda URDF is not present)")
        return
    sockets = {"A0": (400.0, -175.0, 100.0), "A1": (400.0, -125.0, 100.0),
               "B0": (400.0, 125.0, 100.0), "B1": (400.0, 175.0, 100.0)}
    spacings = [("A0", "A1", 50.0), ("B0", "B1", 50.0)]
    st = ContactSettings(candidates=500, random_draws=0)
    chain = Chain(model)
    fast = SelfMotionIK(chain)  # compiles (cached) once per model
    slow = SelfMotionIK(chain)
    slow.nik = NumericalIK(chain, compiled=False)
    plan_contact(model, sockets, spacings, 40, st, ik=fast)  # warm
    t_fast, p = median_time(lambda: plan_contact(model, sockets, spacings, 40, st, ik=fast),
                            args.repeats)
    t_slow, q = median_time(lambda: plan_contact(model, sockets, spacings, 40, st, ik=slow),
                            args.slow_repeats)
    r = p.report
    print(f"contact plan (Panda, 4 sockets x {st.candidates} candidates, 40 rows): median "
          f"{t_fast:.2f} s over {args.repeats} runs (goal <= 15 s), D-efficiency "
          f"{r['efficiency']:.3f}; stages of the last: "
          + ", ".join(f"{k} {v:.2f}" for k, v in r["timings_s"].items()))
    same = bool(np.allclose(p.q, q.q))
    print(f"  the same plan, numerical IK in the SX virtual machine: {t_slow:.2f} s "
          f"({args.slow_repeats} run{'s' if args.slow_repeats > 1 else ''}): "
          f"{t_slow / t_fast:.1f}x; same plan: {same}")


def choose_speed(args):
    from symcal.analysis.selection import synthetic_contact_campaign
    from symcal.planning.choose import choose_rows

    model = _panda()
    if model is None:
        print("choose: skipped (the MUKCa Panda URDF is not present)")
        return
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
