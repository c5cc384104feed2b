"""Which recorded rows would have been enough: chosen subsets against random ones, on real data.

For every robot folder under ``--data`` (as ``mukca_holdout.py``: the nominal
URDF imported with the parameters a contact + spacing campaign identifies)
and every seed of the 70/30 split of every socket:

- the 70% are the candidates. ``symcal plan --choose-from`` keeps K of them
  (K = 15, 20, 30, 40, 60, and all), the default criterion (``task``: the
  mean predicted error over the recorded rows), nothing tuned on these robots;
- the same fit as ``symcal solve`` (its defaults) uses only those K rows and
  the spacings between the sockets they keep;
- the 30% no fit saw judge it: held-out consistency and spacing error;
- the baseline: the median of ``--draws`` random K-row subsets of the same
  70% (every socket used keeping at least 2 rows, as the choice), over the
  sizes of the K grid and larger ones, so the random size that matches the
  chosen K's held-out consistency can be read off (linear interpolation of
  the random medians; "more than all" when even all the 70% do not match).

Writes ``plan_real.json``, ``.md`` (the table) and ``.png`` into ``--out``.

    python studies/plan_real.py [--data ../shared/data/mukca/data] [--seeds 5]
        [--draws 20] [--robots panda_3,panda_7] [--jobs 2] [--out paper_figures]
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from _common import parse, pyplot
from mukca_holdout import SHARED, nominal_urdf

KS = (15, 20, 30, 40, 60)
#: random subset sizes beyond the K grid, as multiples of 30 (for the equivalent size)
EXTRA = (45, 75, 90, 120, 150, 180)


def _load(robot, urdf_dir, data_dir):
    from symcal.analysis.selection import select_identified
    from symcal.measurements.importers.mukca import campaign_from_mukca
    from symcal.robots.urdf import model_from_urdf

    model, _ = select_identified(model_from_urdf(nominal_urdf(robot, urdf_dir), "ball_link")[0])
    campaign, _ = campaign_from_mukca(Path(data_dir) / robot, 50.0)
    return model, campaign


def one_split(robot, seed, draws, urdf_dir, data_dir) -> dict:
    """Chosen and random subsets of one robot's 70/30 split."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from symcal.fit.identify import Identification, SolveOptions
    from symcal.planning.choose import choose_rows, random_subset
    from symcal.use.evaluate import evaluate_contacts, split_campaign

    model, campaign = _load(robot, urdf_dir, data_dir)
    train, test = split_campaign(campaign, 0.7, seed)
    cand = np.flatnonzero(train.kind == "contact")
    n = len(cand)
    gid = {g: i for i, g in enumerate(dict.fromkeys(map(str, train.group[cand])))}
    group = np.array([gid[str(g)] for g in train.group[cand]])

    def with_spacings(rows):
        groups = set(map(str, train.group[rows]))
        extra = [i for i, a, b, _ in train.spacing_pairs() if a in groups and b in groups]
        return train.subset(np.sort(np.concatenate([rows, np.array(extra, int)])))

    def score(sub):
        r = Identification(model, sub).solve(SolveOptions())
        e = evaluate_contacts(model.with_deviations(r.deviations()), test)
        return {"consistency_mm": e["consistency_rms_mm"], "spacing_mm": e["spacing_mean_mm"],
                "verdict": r.verdict}

    rng = np.random.default_rng(1000 + seed)
    out = {"robot": robot, "seed": seed, "candidates": int(n), "chosen": {}, "random": {}}
    all_rows = score(train)
    out["all"] = all_rows
    for k in KS:
        if k >= n:
            continue
        t = time.perf_counter()
        ch = choose_rows(model, train, k, random_draws=0)
        t_choose = time.perf_counter() - t
        out["chosen"][str(k)] = {**score(ch.campaign), "choose_s": t_choose,
                                 "sockets": ch.report["groups_kept"],
                                 "spacings": ch.report["spacings_kept"]}
    for k in sorted({*KS, *EXTRA}):
        if k >= n:
            continue
        res = [score(with_spacings(cand[random_subset(group, k, 2, rng)])) for _ in range(draws)]
        out["random"][str(k)] = {
            "consistency_median_mm": float(np.median([r["consistency_mm"] for r in res])),
            "consistency_q25_mm": float(np.quantile([r["consistency_mm"] for r in res], 0.25)),
            "consistency_q75_mm": float(np.quantile([r["consistency_mm"] for r in res], 0.75)),
            "spacing_median_mm": float(np.median([r["spacing_mm"] for r in res])),
            "draws": draws}
    out["random"][str(n)] = {"consistency_median_mm": all_rows["consistency_mm"],
                             "consistency_q25_mm": all_rows["consistency_mm"],
                             "consistency_q75_mm": all_rows["consistency_mm"],
                             "spacing_median_mm": all_rows["spacing_mm"], "draws": 1}
    out["equivalent"] = {k: equivalent_size(v["consistency_mm"], out["random"])
                         for k, v in out["chosen"].items()}
    return out


def equivalent_size(value, random: dict):
    """The random subset size whose median held-out consistency equals `value` (linear
    interpolation between the sizes drawn; at least the smallest size drawn). None when
    even all the candidates (the largest size) do not reach it."""
    sizes = sorted(int(k) for k in random)
    med = [random[str(s)]["consistency_median_mm"] for s in sizes]
    if med[0] <= value:
        return float(sizes[0])
    for (s0, m0), (s1, m1) in zip(zip(sizes, med), zip(sizes[1:], med[1:])):
        if m1 <= value:
            return float(s0 + (s1 - s0) * (m0 - value) / (m0 - m1))
    return None


def main(argv=None):
    args = parse(__doc__, argv, data=(str, str(SHARED / "data"), "robot folders"),
                 urdf=(str, str(SHARED / "urdf"), "nominal URDFs"),
                 seeds=(int, 5, "seeds of the 70/30 split"),
                 draws=(int, 20, "random subsets per size"),
                 robots=(str, "", "comma-separated robot folders (default: all)"),
                 jobs=(int, 2, "worker processes"),
                 replot=(bool, False, "redraw the table and figure from --out's plan_real.json"))
    from joblib import Parallel, delayed

    out = Path(args.out)
    if args.replot:
        saved = json.loads((out / "plan_real.json").read_text())
        results = saved["results"]
        s = summary(results)
        table = summary_table(results, s)
        print(table)
        (out / "plan_real.md").write_text(table + "\n")
        saved["summary"] = s
        (out / "plan_real.json").write_text(json.dumps(saved, indent=1) + "\n")
        plot(results, out / "plan_real.png")
        return results
    robots = sorted(p.name for p in Path(args.data).iterdir() if p.is_dir())
    if args.robots:
        robots = [r for r in robots if r in args.robots.split(",")]
    robots = [r for r in robots if nominal_urdf(r, Path(args.urdf)) is not None]
    tasks = [(r, s) for r in robots for s in range(args.seeds)]
    t0 = time.perf_counter()
    runs = Parallel(n_jobs=args.jobs, backend="loky")(
        delayed(one_split)(r, s, args.draws, Path(args.urdf), args.data) for r, s in tasks)
    results = {r: [x for x in runs if x["robot"] == r] for r in robots}
    s = summary(results)
    table = summary_table(results, s)
    print(table)
    (out / "plan_real.md").write_text(table + "\n")
    (out / "plan_real.json").write_text(json.dumps(
        {"results": results, "summary": s, "seconds": time.perf_counter() - t0,
         "seeds": args.seeds, "draws": args.draws}, indent=1) + "\n")
    plot(results, out / "plan_real.png")
    print(f"wrote {out}/plan_real.md, .json and .png ({time.perf_counter() - t0:.0f} s)")
    return results


def summary(results) -> dict:
    """Per robot and K: mean over seeds of the chosen and the median-random consistency,
    seeds won, and the equivalent random size."""
    per = {}
    for robot, runs in results.items():
        rows = {}
        for k in KS:
            ks = str(k)
            have = [r for r in runs if ks in r["chosen"] and ks in r["random"]]
            if not have:
                continue
            ch = [r["chosen"][ks]["consistency_mm"] for r in have]
            rd = [r["random"][ks]["consistency_median_mm"] for r in have]
            eq = [r["equivalent"][ks] for r in have]
            rows[ks] = {"chosen_mm": float(np.mean(ch)), "random_median_mm": float(np.mean(rd)),
                        "seeds_won": int(sum(a <= b for a, b in zip(ch, rd))),
                        "seeds": len(have),
                        "chosen_spacing_mm": float(np.mean([r["chosen"][ks]["spacing_mm"]
                                                            for r in have])),
                        "random_spacing_mm": float(np.mean([r["random"][ks]["spacing_median_mm"]
                                                            for r in have])),
                        # "more than all" counts as all the candidates: a lower bound
                        "equivalent_rows": float(np.mean([r["candidates"] if e is None else e
                                                          for r, e in zip(have, eq)])),
                        "equivalent_more_than_all": int(sum(e is None for e in eq)),
                        "choose_s": float(np.median([r["chosen"][ks]["choose_s"]
                                                     for r in have]))}
        per[robot] = {"K": rows, "all_mm": float(np.mean([r["all"]["consistency_mm"]
                                                          for r in runs])),
                      "candidates": runs[0]["candidates"]}
    eq30 = [v["K"]["30"]["equivalent_rows"] for v in per.values() if "30" in v["K"]]
    won = all(v["chosen_mm"] <= v["random_median_mm"] for p in per.values()
              for k, v in p["K"].items() if int(k) <= 40)
    dsp = [v["chosen_spacing_mm"] - v["random_spacing_mm"] for p in per.values()
           for k, v in p["K"].items() if int(k) <= 40]
    return {"per_robot": per, "chosen_beats_random_every_robot_K_le_40": bool(won),
            "equivalent_rows_K30_mean": float(np.mean(eq30)) if eq30 else None,
            "equivalent_ratio_K30_mean": float(np.mean(eq30) / 30) if eq30 else None,
            "spacing_change_K_le_40_mean_mm": float(np.mean(dsp)) if dsp else None,
            "spacing_change_K_le_40_worst_mm": float(np.max(dsp)) if dsp else None}


def summary_table(results, s) -> str:
    lines = ["| robot | candidates | " + " | ".join(f"K={k}" for k in KS) + " | all |",
             "|---|---|" + "---|" * (len(KS) + 1)]
    for robot, p in s["per_robot"].items():
        cells = []
        for k in KS:
            v = p["K"].get(str(k))
            if v is None:
                cells.append("-")
                continue
            eq = f"{v['equivalent_rows']:.0f}" + ("+" if v["equivalent_more_than_all"] else "")
            cells.append(f"{v['chosen_mm']:.3f} / {v['random_median_mm']:.3f} "
                         f"({v['seeds_won']}/{v['seeds']}; ≈{eq})")
        lines.append(f"| {robot} | {p['candidates']} | " + " | ".join(cells)
                     + f" | {p['all_mm']:.3f} |")
    lines += ["", "Held-out consistency [mm], chosen K rows / median of the random K-row "
              "subsets, means over the seeds (seeds where the choice is at least as good; "
              "≈ the random size that matches the choice, + where on some seed even all the "
              "candidates do not: counted as all). `all`: every row of the 70%.", "",
              f"- chosen ≤ median random for every robot and K ≤ 40: "
              f"{'yes' if s['chosen_beats_random_every_robot_K_le_40'] else 'no'}",
              f"- K = 30: the matching random size, averaged over the robots: "
              f"{s['equivalent_rows_K30_mean']:.1f} rows "
              f"({s['equivalent_ratio_K30_mean']:.2f} × 30)",
              f"- held-out spacing error, chosen minus median random, over robots and K ≤ 40: "
              f"{1000 * s['spacing_change_K_le_40_mean_mm']:+.1f} µm on average (worst "
              f"{1000 * s['spacing_change_K_le_40_worst_mm']:+.1f} µm)"]
    return "\n".join(lines)


def _no_label():
    from matplotlib.ticker import NullFormatter
    return NullFormatter()


def plot(results, path):
    """Held-out consistency against rows kept, chosen and random, one panel per robot."""
    plt = pyplot()
    robots = list(results)
    ncol = 3
    nrow = int(np.ceil(len(robots) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    for ax, robot in zip(axes.flat, robots):
        runs = results[robot]
        sizes = sorted({int(k) for r in runs for k in r["random"]})
        sizes = [s for s in sizes if all(str(s) in r["random"] for r in runs)]
        med = [np.mean([r["random"][str(s)]["consistency_median_mm"] for r in runs])
               for s in sizes]
        q25 = [np.mean([r["random"][str(s)]["consistency_q25_mm"] for r in runs]) for s in sizes]
        q75 = [np.mean([r["random"][str(s)]["consistency_q75_mm"] for r in runs]) for s in sizes]
        ax.fill_between(sizes, q25, q75, color="0.8", label="random, quartiles")
        ax.plot(sizes, med, "o-", color="0.4", ms=3, label="random, median")
        ks = [k for k in KS if all(str(k) in r["chosen"] for r in runs)]
        ax.plot(ks, [np.mean([r["chosen"][str(k)]["consistency_mm"] for r in runs]) for k in ks],
                "s-", color="C3", label="chosen (plan --choose-from)")
        ax.axhline(np.mean([r["all"]["consistency_mm"] for r in runs]), ls="--", color="C0",
                   lw=1, label="all rows of the 70%")
        ax.set_xscale("log")
        ticks = [t for t in (15, 20, 30, 40, 60, 100, 200, 400) if t <= max(sizes)]
        ax.set_xticks(ticks, [str(t) for t in ticks])
        ax.xaxis.set_minor_formatter(_no_label())
        ax.set_title(f"{robot} ({runs[0]['candidates']} candidate rows)", fontsize=9)
        ax.set_xlabel("contact rows fitted")
        ax.set_ylabel("held-out consistency [mm]")
        ax.grid(alpha=0.3, which="both")
    for ax in list(axes.flat)[len(robots):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"chosen against random subsets of the recorded rows (70/30 splits, "
                 f"{len(results[robots[0]])} seeds; means over seeds)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
