"""Beyond geometry on the real MUKCa robots: joint-error terms, held out, in both protocols.

For every robot folder under ``--data`` (as ``mukca_holdout.py``: the nominal
URDF imported with the parameters a contact + spacing campaign identifies):

- the geometric fit (symcal's default);
- harmonics ``a sin(k q) + b cos(k q)`` on every joint, orders 1 and 2;
- gravity compliance ``c tau(q)`` on every joint (the proxy torques of 1 kg at
  the middle of every link), alone and with harmonics of order 2;
- ``auto``: the candidates compared by the evidence (``symcal solve
  --nongeometric auto``: no constant chosen on these robots, so leave one
  robot out chooses exactly what all nine choose).

Each is scored on rows no fit saw: a 70/30 split of every socket over
``--seeds`` seeds, and a fit on the authors' position tested on the others.
Writes ``nongeometric.json``, ``.md`` (the table) and ``.png`` into ``--out``.

    python studies/nongeometric.py [--data ../shared/data/mukca/data] [--seeds 5]
        [--robots panda_3,panda_7] [--out paper_figures]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from _common import parse, protocol_figure
from mukca_holdout import SHARED, fit_position, nominal_urdf
from symcal.analysis.nongeometric import Terms, solve_nongeometric
from symcal.analysis.selection import select_identified
from symcal.fit.identify import Identification, SolveOptions
from symcal.measurements.importers.mukca import campaign_from_mukca
from symcal.robots.urdf import model_from_urdf
from symcal.use.evaluate import evaluate_contacts, position_of, split_campaign

#: label -> what ``--nongeometric`` gets
VARIANTS = {"geometric": "none", "h1": Terms(1), "h2": Terms(2),
            "compliance": Terms(0, True), "compliance+h2": Terms(2, True), "auto": "auto"}


def fit_all(model, train, test) -> dict:
    """Every variant on one training set, scored on `test`; one solve per distinct model."""
    memo = {}

    def solve(m, c, o, x0=None):
        key = tuple(m.terms)
        if key not in memo:  # auto's candidates reuse the variants' solves where they are one
            t0 = time.perf_counter()
            memo[key] = (Identification(m, c).solve(o, x0=x0), time.perf_counter() - t0)
        return memo[key][0]

    out = {}
    for label, mode in VARIANTS.items():
        m, r = solve_nongeometric(model, train, SolveOptions(), mode, solve=solve)
        e = evaluate_contacts(m.with_deviations(r.deviations()), test)
        ng = r.solver["nongeometric"]
        out[label] = {"consistency_mm": e["consistency_rms_mm"],
                      "spacing_mm": e["spacing_mean_mm"], "verdict": r.verdict,
                      "n_terms": len(m.terms), "log_evidence": r.solver["prior"]["log_evidence"],
                      "chosen": ng.get("chosen", label),
                      "fit_s": memo[tuple(m.terms)][1]}
    return out


def main(argv=None):
    args = parse(__doc__, argv, data=(str, str(SHARED / "data"), "robot folders"),
                 urdf=(str, str(SHARED / "urdf"), "nominal URDFs"),
                 seeds=(int, 5, "seeds of the 70/30 split"),
                 robots=(str, "", "comma-separated robot folders (default: all)"))
    out = Path(args.out)
    robots = sorted(p for p in Path(args.data).iterdir() if p.is_dir())
    if args.robots:
        want = args.robots.split(",")
        robots = [p for p in robots if p.name in want]
    results = {}
    for folder in robots:
        urdf = nominal_urdf(folder.name, Path(args.urdf))
        if urdf is None:
            print(f"{folder.name}: no nominal URDF in {args.urdf}; skipped")
            continue
        t0 = time.perf_counter()
        model, _ = select_identified(model_from_urdf(urdf, "ball_link")[0])
        campaign, _ = campaign_from_mukca(folder, 50.0)
        positions = sorted({position_of(g) for g in campaign.contact_groups})
        res = {"split": [fit_all(model, *split_campaign(campaign, 0.7, seed))
                         for seed in range(args.seeds)]}
        if len(positions) > 1:
            fit = fit_position(positions)
            res["fit_on"] = {"position": fit,
                             **fit_all(model, *split_campaign(campaign, fit_on=fit))}
        results[folder.name] = res
        print(f"{folder.name}: done in {time.perf_counter() - t0:.0f} s; auto chose "
              f"{', '.join(r['auto']['chosen'] for r in res['split'])}"
              + (f" (fit-on-one: {res['fit_on']['auto']['chosen']})" if "fit_on" in res else ""),
              flush=True)
    table = summary_table(results)
    print(table)
    (out / "nongeometric.md").write_text(table + "\n")
    (out / "nongeometric.json").write_text(json.dumps({"results": results}, indent=2) + "\n")
    plot(results, out / "nongeometric.png")
    print(f"wrote {out}/nongeometric.md, .json and .png")
    return results


def _rows(res, proto):
    return res["split"] if proto == "split" else ([res["fit_on"]] if "fit_on" in res else [])


def _mean(rows, label, key):
    vals = [r[label][key] for r in rows if r[label][key] is not None]
    return float(np.mean(vals)) if vals else float("nan")


def summary(results) -> dict:
    """Per protocol: the mean change of every variant against the geometric fit."""
    out = {}
    for proto in ("split", "fit_on"):
        per = {}
        for label in VARIANTS:
            ratio, dspace = [], []
            for res in results.values():
                rows = _rows(res, proto)
                if not rows:
                    continue
                g = _mean(rows, "geometric", "consistency_mm")
                ratio.append(_mean(rows, label, "consistency_mm") / g - 1)
                dspace.append(_mean(rows, label, "spacing_mm")
                              - _mean(rows, "geometric", "spacing_mm"))
            if ratio:
                per[label] = {"consistency_change_mean": float(np.mean(ratio)),
                              "consistency_change_worst": float(np.max(ratio)),
                              "spacing_change_mean_mm": float(np.nanmean(dspace)),
                              "spacing_change_worst_mm": float(np.nanmax(dspace))}
        out[proto] = per
    return out


def summary_table(results) -> str:
    labels = list(VARIANTS)
    lines = ["| robot | protocol | " + " | ".join(labels) + " | auto chose |",
             "|---|---|" + "---|" * (len(labels) + 1)]
    for robot, res in results.items():
        for proto in ("split", "fit_on"):
            rows = _rows(res, proto)
            if not rows:
                continue
            cells = [f"{_mean(rows, k, 'consistency_mm'):.3f} / {_mean(rows, k, 'spacing_mm'):.3f}"
                     for k in labels]
            chose = ", ".join(r["auto"]["chosen"] for r in rows)
            name = (f"70/30 split, {len(rows)} seeds" if proto == "split"
                    else f"fit on {res['fit_on']['position']}")
            lines.append(f"| {robot} | {name} | " + " | ".join(cells) + f" | {chose} |")
    s = summary(results)
    lines += ["", "Held-out consistency / spacing error [mm], means over the seeds. Against the "
              "geometric fit, averaged over the robots:", ""]
    for proto, per in s.items():
        for label, v in per.items():
            if label == "geometric":
                continue
            lines.append(f"- {'split' if proto == 'split' else 'fit on one position'}, {label}: "
                         f"consistency {100 * v['consistency_change_mean']:+.1f}% (worst robot "
                         f"{100 * v['consistency_change_worst']:+.1f}%), spacing "
                         f"{1000 * v['spacing_change_mean_mm']:+.1f} µm (worst "
                         f"{1000 * v['spacing_change_worst_mm']:+.1f} µm)")
    return "\n".join(lines)


def plot(results, path):
    """Held-out consistency and spacing error of every variant, relative to the geometric fit."""
    robots = list(results)
    labels = [k for k in VARIANTS if k != "geometric"]
    keys = ("consistency_mm", "spacing_mm")

    def bars(proto, row):
        out = []
        for k, label in enumerate(labels):
            vals = []
            for r in robots:
                rows = _rows(results[r], proto)
                if not rows:
                    vals.append(np.nan)
                    continue
                g, v = _mean(rows, "geometric", keys[row]), _mean(rows, label, keys[row])
                vals.append(100 * (v / g - 1) if row == 0 else 1000 * (v - g))
            out.append((label, "k" if label == "auto" else f"C{k}", vals))
        return out

    axes = protocol_figure(
        robots, ("held-out consistency,\nchange against geometric [%]",
                 "held-out spacing error,\nchange against geometric [µm]"), bars, path,
        "below zero: better than the geometric fit. No bar: a single plate position "
        "(no fit-on protocol)", ncol=len(labels), zero=True)
    return axes


if __name__ == "__main__":
    main()
