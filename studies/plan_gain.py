"""Planned against random campaigns: predicted and Monte-Carlo precision, and the gauge-move error.

The paper's setting: TX60, 4 spheres, stand-offs 150/200 mm, the true robot
deviating by the paper's Table 2, centring noise 0.02 mm (0.05 mm on z).

1. ``symcal plan``'s planner picks 60 poses + 10 pairs from the candidates
   (criterion D_s); the report gives the D-efficiency against the certified
   bound.
2. Predicted gain: D_s and the worst std of the plan against the median of
   100 random campaigns of 100 poses + 10 pairs from the same candidates, and
   from ``symcal simulate``'s own random views; and the D_s of random
   campaigns of 60 to 200 poses.
3. Realised gain: ``--draws`` noise draws on the plan, each solved by symcal
   (the Identification built once): the Monte-Carlo std of every parameter
   against the plan's prediction. The same number of random 100-pose
   campaigns (a new random campaign per draw, both sources), each solved,
   and for every solve the gauge-move error of the paper's verification
   (50 moves) on the true robot. A second plan of the same budget uses the
   ``task`` criterion with the mean predicted gauge-move variance
   (:func:`symcal.planning.design.gauge_task_matrix`, 200 other moves).

Writes ``plan_gain.{json,md,png}`` into ``--out``.

    python studies/plan_gain.py [--draws 200] [--mc-draws 500] [--out paper_figures]
"""

from __future__ import annotations

import json
import time

import numpy as np

from _common import parse, pyplot
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import load_model
from symcal.planning import design as D
from symcal.planning.candidates import CandidateSettings
from symcal.planning.plan import PlanSettings, _random_figures, plan_campaign
from symcal.sim.simulate import SimulationSettings, measurements_for_plan, simulate_campaign
from symcal.sim.truth import paper_deviations
from symcal.use.verify import VerifySettings, gauge_moves

SPHERES = {"S1": (420.0, -200.0, -200.0), "S2": (420.0, 200.0, -200.0),
           "S3": (500.0, 0.0, -100.0), "S4": (350.0, 0.0, -300.0)}
SIGMA, SIGMA_Z = 0.02, 0.05


def _solve_and_verify(model, campaign, p_true, vs, ident=None, rng=None):
    ident = ident or Identification(model, campaign)
    r = ident.solve(SolveOptions(), xyz=campaign.xyz)
    p_test = model.with_deviations(r.deviations()).nominal_vector()
    g = gauge_moves(model, p_test, p_true, vs)
    return r, g["mean_mm"]


def main(argv=None):
    args = parse(__doc__, argv, draws=(int, 200, "draws per campaign kind for the gauge moves"),
                 mc_draws=(int, 500, "noisy solves of the plan for its Monte-Carlo std"),
                 views=(int, 120, "candidate views per sphere and stand-off"),
                 copt_iters=(int, 400, "Frank-Wolfe iterations of each c-optimal bound"),
                 jobs=(int, 2, "worker processes of the Monte Carlo"),
                 scheduler=(str, None, "tcp://HOST:PORT of a dask.distributed scheduler"))
    t0 = time.perf_counter()
    model = load_model("tx60")
    spheres = {k: np.array(v) for k, v in SPHERES.items()}
    cs = CandidateSettings(views_per_sphere=args.views, seed=args.seed)
    plan = plan_campaign(model, spheres, PlanSettings(60, 10, random_draws=100, seed=args.seed), cs)
    # the same budget planned for the verification itself: mean gauge-move variance
    from symcal.use.verify import plan_gauge_moves
    moves = plan_gauge_moves(model, model.nominal_vector(), VerifySettings(n_moves=200, seed=7))
    Qg = D.gauge_task_matrix(model, moves["qa"], moves["qb"], model.identified)
    plan_t = plan_campaign(model, spheres, PlanSettings(60, 10, criterion="task", random_draws=0,
                                                        seed=args.seed), cs, task_matrix=Qg)
    rep = plan.report
    names = rep["parameters"]
    # -- predicted: random campaigns of several sizes from the same candidates ------------
    c = plan.candidates
    blk, groups = D.blocks_from_campaign(model, c.campaign(), c.spheres)
    rng = np.random.default_rng(args.seed + 100)
    allowed = np.ones(blk.n, bool)
    sizes = [60, 80, 100, 120, 150, 200]
    curve = {n: _random_figures(blk, allowed, n, 10, 100, rng) for n in sizes}
    sim100 = None
    # `symcal simulate`'s random views of the same spheres, 100 poses + 10 pairs
    from symcal.planning.plan import _simulate_baseline
    sim100 = _simulate_baseline(model, spheres, 100, 10, cs, 100, args.seed + 200, SIGMA)
    # -- certified: the best any 60-pose plan can do for each parameter alone ---------------
    # (c-optimality: the relaxation of min var(theta_i); its certified bound is a lower
    # bound on that variance for every integer plan of 60 poses + 10 pairs)
    c_opt = {}
    std_r100 = dict(zip(names, curve[100]["std"]))
    for i, n in enumerate(names):
        Q = np.zeros((blk.p, blk.p))
        Q[i, i] = 1.0
        blk.Q = Q
        _, _, info = D.relax(blk, 60, 10, "task", polish=False, iters=args.copt_iters)
        c_opt[n] = float(np.sqrt(max(-info["bound"], 0.0)) * blk.x_to_file[i])
    blk.Q = None
    beyond = [n for n in names if c_opt[n] > std_r100[n]]
    # -- realised: Monte Carlo, through symcal.sim.montecarlo --------------------------------------
    from symcal.sim.montecarlo import run
    study = PlanMC(plan.campaign, plan_t.campaign, c.campaign(), c.n_point, c.n_pair,
                   args.draws, args.seed)
    res = run(study, max(args.mc_draws, args.draws), seed=args.seed + 300, n_jobs=args.jobs,
              scheduler=args.scheduler, desc="plan Monte Carlo")
    est = np.array([d["estimate"] for d in res if d["estimate"] is not None])
    pick = lambda key: [d[key] for d in res if d.get(key) is not None]
    gauge_plan, gauge_task = pick("gauge_plan"), pick("gauge_task")
    gauge_rand, gauge_sim = pick("gauge_random"), pick("gauge_simulate")
    mc_std = est.std(axis=0, ddof=1)
    pred = np.array(rep["plan"]["std"])
    ratio = mc_std / pred
    r100 = curve[100]
    out = {
        "setting": {"model": model.name, "spheres": SPHERES, "sigma_mm": SIGMA,
                    "sigma_z_mm": SIGMA_Z, "truth": "paper Table 2 deviations",
                    "draws": args.draws, "seed": args.seed},
        "candidates": rep["candidates"]["points"], "candidate_pairs": rep["candidates"]["pairs"],
        "plan": {"poses": 60, "pairs": 10, "ds": rep["value"], "bound": rep["bound"],
                 "efficiency": rep["efficiency"],
                 "worst_length_std_mm": rep["plan"]["worst_length_std_mm"],
                 "worst_angle_std_deg": rep["plan"]["worst_angle_std_deg"],
                 "rows_per_sphere": rep["rows_per_sphere"],
                 "rows_per_standoff_mm": rep["rows_per_standoff_mm"],
                 "observability": rep["plan"]["observability"],
                 "timings_s": rep["timings_s"]},
        "plan_task": {k: plan_t.report["plan"][k] for k in ("ds", "worst_length_std_mm",
                                                            "worst_angle_std_deg")},
        "predicted_gauge_std_mm": {
            "plan_60": _gauge_std(blk, plan, Qg), "plan_60_gauge_task": _gauge_std(blk, plan_t, Qg),
            "random_100_same_candidates_median": float(np.median(
                [_gauge_std(blk, None, Qg, rng) for _ in range(100)]))},
        "random_100_same_candidates": {k: r100[k] for k in ("ds", "worst_length_std_mm",
                                                             "worst_angle_std_deg")},
        "random_100_simulate_views": {k: sim100[k] for k in ("ds", "worst_length_std_mm",
                                                              "worst_angle_std_deg")},
        "random_curve": {str(n): {k: curve[n][k] for k in ("ds", "worst_length_std_mm",
                                                            "worst_angle_std_deg")}
                         for n in sizes},
        "equivalent_random_poses": rep["random_equivalent_poses"],
        "c_optimal_std_lower_bound": c_opt,
        "random_100_std": std_r100,
        "out_of_reach_at_60": beyond,
        "monte_carlo": {"solved": int(len(est)), "predicted_std": dict(zip(names, pred.tolist())),
                        "mc_std": dict(zip(names, mc_std.tolist())),
                        "ratio": dict(zip(names, ratio.tolist())),
                        "worst_ratio_deviation": float(np.max(np.abs(ratio - 1)))},
        "gauge_move_mean_mm": {
            "plan_60": {"median": float(np.median(gauge_plan)), "n": len(gauge_plan)},
            "plan_60_gauge_task": {"median": float(np.median(gauge_task)), "n": len(gauge_task)},
            "random_100_same_candidates": {"median": float(np.median(gauge_rand)),
                                           "n": len(gauge_rand)},
            "random_100_simulate_views": {"median": float(np.median(gauge_sim)),
                                          "n": len(gauge_sim)}},
        "runtime_s": time.perf_counter() - t0,
    }
    from pathlib import Path
    outdir = Path(args.out)
    (outdir / "plan_gain.json").write_text(json.dumps(out, indent=1) + "\n")
    md = _table(out)
    (outdir / "plan_gain.md").write_text(md)
    _figure(out, names, rep, curve, sizes, gauge_plan, gauge_task, gauge_rand, gauge_sim,
            outdir / "plan_gain.png")
    print(md)


class PlanMC:
    """One Monte-Carlo draw of the study: the plan solved, and (first `n_gauge` draws) the
    gauge moves after calibration from the plan, the task plan, a random 100-pose campaign
    from the candidates and one from ``symcal simulate``'s views."""

    def __init__(self, plan, plan_task, candidates, n_point, n_pair, n_gauge, seed):
        self.plan, self.plan_task, self.candidates = plan, plan_task, candidates
        self.n_point, self.n_pair, self.n_gauge, self.seed = n_point, n_pair, n_gauge, seed

    def describe(self):
        return {"n_gauge": self.n_gauge, "seed": self.seed, "rows": int(self.plan.n_rows)}

    def setup(self):
        model = load_model("tx60")
        devs = paper_deviations()
        return {"model": model, "devs": devs,
                "p_true": model.with_deviations(devs).nominal_vector(),
                "ident": Identification(model, self.plan),
                "ident_t": Identification(model, self.plan_task), "vs": VerifySettings(),
                "point_rows": self.candidates.point_rows,
                "pairs": self.candidates.distance_pairs}

    def draw(self, state, k, rng):
        model, devs, p_true, vs = state["model"], state["devs"], state["p_true"], state["vs"]
        names = list(model.identified)
        out = {"estimate": None}
        camp, _ = measurements_for_plan(model, self.plan, devs, SIGMA, SIGMA_Z, rng)
        if k >= self.n_gauge:  # the std only
            r = state["ident"].solve(SolveOptions(), xyz=camp.xyz)
            if r.calibrated:
                out["estimate"] = [r.parameters[n]["deviation"] for n in names]
            return out
        r, g = _solve_and_verify(model, camp, p_true, vs, state["ident"])
        if r.calibrated:
            out["estimate"] = [r.parameters[n]["deviation"] for n in names]
            out["gauge_plan"] = g
        camp, _ = measurements_for_plan(model, self.plan_task, devs, SIGMA, SIGMA_Z, rng)
        r, g = _solve_and_verify(model, camp, p_true, vs, state["ident_t"])
        out["gauge_task"] = g if r.calibrated else None
        pts = state["point_rows"][rng.choice(self.n_point, 100, replace=False)]
        pr = state["pairs"][rng.choice(self.n_pair, 10, replace=False)]
        camp, _ = measurements_for_plan(model, self.candidates.subset(np.r_[pts, pr.ravel()]),
                                        devs, SIGMA, SIGMA_Z, rng)
        r, g = _solve_and_verify(model, camp, p_true, vs)
        out["gauge_random"] = g if r.calibrated else None
        st = SimulationSettings(spheres=tuple(SPHERES.values()), poses_per_sphere=25, n_pairs=10,
                                sigma=SIGMA, sigma_z=SIGMA_Z, seed=int(rng.integers(2**31)))
        camp, _ = simulate_campaign(model, devs, st)
        r, g = _solve_and_verify(model, camp, p_true, vs)
        out["gauge_simulate"] = g if r.calibrated else None
        return out


def _gauge_std(blk, plan, Q, rng=None):
    """Predicted std of an executed gauge length [mm]: sqrt(trace(Q S^-1))."""
    w, v = np.zeros(blk.n), np.zeros(blk.m)
    if plan is None:
        w[rng.choice(blk.n, 100, replace=False)] = 1
        v[rng.choice(blk.m, 10, replace=False)] = 1
    else:
        w[plan.points], v[plan.pairs] = 1, 1
    return float(np.sqrt(np.sum(Q * np.linalg.inv(D.design(blk, w, v).S))))


def _table(o) -> str:
    p, r, s = o["plan"], o["random_100_same_candidates"], o["random_100_simulate_views"]
    g = o["gauge_move_mean_mm"]
    mc = o["monte_carlo"]
    rows = [
        "| campaign | poses + pairs | D_s | worst length std [µm] | worst angle std [mdeg] | "
        "median gauge-move error [µm] |",
        "|---|---|---|---|---|---|",
        f"| planned (D_s) | 60 + 10 | {p['ds']:.2f} | {p['worst_length_std_mm'] * 1e3:.1f} | "
        f"{p['worst_angle_std_deg'] * 1e3:.2f} | {g['plan_60']['median'] * 1e3:.1f} |",
        f"| planned (task: gauge-move variance) | 60 + 10 | {o['plan_task']['ds']:.2f} | "
        f"{o['plan_task']['worst_length_std_mm'] * 1e3:.1f} | "
        f"{o['plan_task']['worst_angle_std_deg'] * 1e3:.2f} | "
        f"{g['plan_60_gauge_task']['median'] * 1e3:.1f} |",
        f"| random, same candidates (median) | 100 + 10 | {r['ds']:.2f} | "
        f"{r['worst_length_std_mm'] * 1e3:.1f} | {r['worst_angle_std_deg'] * 1e3:.2f} | "
        f"{g['random_100_same_candidates']['median'] * 1e3:.1f} |",
        f"| random, `symcal simulate` views (median) | 100 + 10 | {s['ds']:.2f} | "
        f"{s['worst_length_std_mm'] * 1e3:.1f} | {s['worst_angle_std_deg'] * 1e3:.2f} | "
        f"{g['random_100_simulate_views']['median'] * 1e3:.1f} |",
    ]
    text = "\n".join(rows)
    text += (f"\n\nD-efficiency of the plan against the certified bound {p['bound']:.2f}: "
             f"{p['efficiency']:.3f} ({o['candidates']} point candidates, "
             f"{o['candidate_pairs']} pair candidates). A random campaign from the same "
             f"candidates needs about {o['equivalent_random_poses']} poses to match the plan's "
             f"D_s and worst stds. Monte Carlo ({mc['solved']} solves of the plan): every "
             f"parameter's std lies within {100 * mc['worst_ratio_deviation']:.1f}% of the "
             f"prediction. Predicted std of a gauge length: plan (D_s) "
             f"{o['predicted_gauge_std_mm']['plan_60'] * 1e3:.1f} µm, plan (task) "
             f"{o['predicted_gauge_std_mm']['plan_60_gauge_task'] * 1e3:.1f} µm, random 100 "
             f"{o['predicted_gauge_std_mm']['random_100_same_candidates_median'] * 1e3:.1f} µm "
             f"(median).\n\nNo plan of 60 poses + 10 pairs from these candidates can reach "
             f"the random 100-pose std of {', '.join(o['out_of_reach_at_60']) or 'any parameter'}: "
             f"the certified c-optimal lower bounds are "
             + ", ".join(f"{n} {o['c_optimal_std_lower_bound'][n] * 1e3:.1f} (random 100: "
                         f"{o['random_100_std'][n] * 1e3:.1f})" for n in o["out_of_reach_at_60"])
             + " [µm or mdeg].\n")
    return text


def _figure(o, names, rep, curve, sizes, gp, gt, gr, gs, path):
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(16, 4.8), gridspec_kw={"width_ratios": [2.2, 1, 1]})
    ax = axs[0]
    ratio = np.array([o["monte_carlo"]["ratio"][n] for n in names])
    ax.axhspan(0.85, 1.15, color="C2", alpha=0.15, label="±15%")
    ax.bar(np.arange(len(names)), ratio, color="C0")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(np.arange(len(names)), names, rotation=60, fontsize=8)
    ax.set_ylabel("Monte-Carlo std / predicted std")
    ax.set_ylim(0.7, 1.3)
    ax.set_title(f"plan, 60 poses + 10 pairs: {o['monte_carlo']['solved']} noisy solves", fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    ax = axs[1]
    ds = [curve[n]["ds"] for n in sizes]
    ax.plot(sizes, ds, "o-", color="0.4", label="random, same candidates (median of 100)")
    ax.axhline(o["plan"]["ds"], color="C0", ls="--", label="plan, 60 poses")
    ax.plot([60], [o["plan"]["ds"]], "*", color="C0", ms=14)
    ax.set_xlabel("point rows (+ 10 pairs)")
    ax.set_ylabel("D_s = log det of the Schur complement")
    ax.set_title("information against campaign size", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, alpha=0.3)
    ax = axs[2]
    data = [np.array(x) * 1e3 for x in (gp, gt, gr, gs)]
    ax.boxplot(data, showfliers=False)
    ax.set_xticks([1, 2, 3, 4], ["plan D_s\n60", "plan task\n60", "random\n100",
                                 "simulate\n100"])
    ax.set_ylabel("mean gauge-move error after calibration [µm]")
    ax.set_title("verification on the true robot (50 moves)", fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
