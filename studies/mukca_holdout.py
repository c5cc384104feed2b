"""Held-out calibration of the real MUKCa robots: nominal, the authors' URDF and symcal on unseen rows.

For every robot folder under ``--data`` (``<robot>/<position>/hole_h.csv``):

1. the nominal URDF is imported exactly (``symcal urdf import``), with the
   parameters a contact + spacing campaign can identify;
2. the joint logs become a contact campaign with 50 mm spacings
   (``symcal import mukca``);
3. two protocols: a 70/30 split of every socket over 5 seeds, and fitting on
   the position the authors fitted on (``front``/``front_center``/...) with
   the other positions held out;
4. on the same held-out rows: the nominal model, the authors' calibrated URDF
   (when ``--calibrated`` has one for the robot) and symcal's default solve.

Writes ``mukca_holdout.json``, ``mukca_holdout.md`` (the table) and
``mukca_holdout.png`` into ``--out``, and prints the table and the
identifiability of one campaign.

    python studies/mukca_holdout.py [--data ../shared/data/mukca/data]
        [--urdf ../shared/data/mukca/urdf] [--calibrated ../shared/data/mukca/calibrated_urdf]
        [--seeds 5] [--out paper_figures]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from _common import parse, pyplot
from symcal.analysis import analyze_campaign
from symcal.evaluate import evaluate_contacts, position_of, split_campaign
from symcal.identify import Identification, SolveOptions
from symcal.importers.mukca import campaign_from_mukca
from symcal.urdf import model_from_urdf, select_identified

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
#: Which nominal URDF a robot folder belongs to, by name prefix.
NOMINAL = {"panda": "panda.urdf", "iiwa": "iiwa14.urdf", "kuka": "iiwa14.urdf",
           "gen3": "gen3lite.urdf", "kinova": "gen3lite.urdf", "dinova": "gen3lite.urdf"}


def nominal_urdf(robot: str, folder: Path) -> Path | None:
    """The nominal URDF of a robot folder: ``<robot>.urdf`` in `folder`, else by name prefix."""
    if (folder / f"{robot}.urdf").is_file():
        return folder / f"{robot}.urdf"
    for prefix, name in NOMINAL.items():
        if robot.lower().startswith(prefix) and (folder / name).is_file():
            return folder / name
    return None


def authors_urdf(robot: str, folder: Path) -> Path | None:
    for name in (robot, robot.replace("_clean", "")):
        for p in sorted((folder / name).glob("*.urdf")) if (folder / name).is_dir() else []:
            return p
    return None


def fit_position(positions) -> str:
    """The position the authors fitted on: the front (centre) one, else the first."""
    for want in ("front_center", "frontcenter", "front"):
        if want in positions:
            return want
    fronts = [p for p in positions if p.startswith("front")]
    return fronts[0] if fronts else positions[0]


def run_protocol(model, authors, train, test) -> dict:
    t0 = time.perf_counter()
    r = Identification(model, train).solve(SolveOptions())
    fit_s = time.perf_counter() - t0
    calibrated = model.with_deviations(r.deviations())
    out = {"verdict": r.verdict, "sigma_factor": r.analysis["sigma_posterior"],
           "rejected": r.residuals["rows_rejected"], "fit_s": fit_s,
           "train_rows": int((train.kind == "contact").sum()),
           "test_rows": int((test.kind == "contact").sum())}
    for label, m in (("nominal", model), ("authors", authors), ("symcal", calibrated)):
        if m is None:
            continue
        e = evaluate_contacts(m, test)
        out[label] = {"consistency_mm": e["consistency_rms_mm"],
                      "spacing_mm": e["spacing_mean_mm"]}
    return out


def main(argv=None):
    args = parse(__doc__, argv, data=(str, str(SHARED / "data"), "robot folders"),
                 urdf=(str, str(SHARED / "urdf"), "nominal URDFs"),
                 calibrated=(str, str(SHARED / "calibrated_urdf"), "the authors' URDFs"),
                 seeds=(int, 5, "seeds of the 70/30 split"))
    out = Path(args.out)
    robots = sorted(p for p in Path(args.data).iterdir() if p.is_dir())
    results, analysis_note = {}, None
    for folder in robots:
        urdf = nominal_urdf(folder.name, Path(args.urdf))
        if urdf is None:
            print(f"{folder.name}: no nominal URDF in {args.urdf}; skipped")
            continue
        model, _ = model_from_urdf(urdf, "ball_link")
        model, _ = select_identified(model)
        a_path = authors_urdf(folder.name, Path(args.calibrated))
        authors = model_from_urdf(a_path, "ball_link")[0] if a_path else None
        campaign, _ = campaign_from_mukca(folder, 50.0)
        positions = sorted({position_of(g) for g in campaign.contact_groups})
        res = {"urdf": urdf.name, "authors_urdf": str(a_path) if a_path else None,
               "positions": positions, "identified": len(model.identified), "split": []}
        for seed in range(args.seeds):
            train, test = split_campaign(campaign, 0.7, seed)
            res["split"].append(run_protocol(model, authors, train, test))
        if len(positions) > 1:
            fit = fit_position(positions)
            train, test = split_campaign(campaign, fit_on=fit)
            res["fit_on"] = {"position": fit, **run_protocol(model, authors, train, test)}
        results[folder.name] = res
        if analysis_note is None:
            a = analyze_campaign(model, campaign)
            analysis_note = {"robot": folder.name, "rank": a["rank"],
                             "n_parameters": a["n_parameters"],
                             "condition_number": a["condition_number"],
                             "unidentifiable": [d["meaning"] for d in a["unidentifiable"]],
                             "redundant_at_import": sorted(set(
                                 f"{k}{i}" for i in range(1, model.n_joints + 2)
                                 for k in ("theta", "d", "a", "alpha")) - set(model.identified))}
        print(f"{folder.name}: done ({len(campaign.contact_groups)} sockets)", flush=True)
    table = summary_table(results)
    print(table)
    if analysis_note:
        print(f"identifiability of {analysis_note['robot']} (all rows): rank "
              f"{analysis_note['rank']} of {analysis_note['n_parameters']}, condition number "
              f"{analysis_note['condition_number']:.3g}; unidentifiable: "
              f"{analysis_note['unidentifiable'] or 'none'}")
    (out / "mukca_holdout.md").write_text(table + "\n")
    (out / "mukca_holdout.json").write_text(json.dumps(
        {"results": results, "analysis": analysis_note}, indent=2) + "\n")
    plot(results, out / "mukca_holdout.png")
    print(f"wrote {out}/mukca_holdout.md, .json and .png")
    return results


def _mean(rows, who, key):
    vals = [r[who][key] for r in rows if who in r and r[who][key] is not None]
    return float(np.mean(vals)) if vals else float("nan")


def _fmt(v) -> str:
    """A table number, or a dash where there is none (no authors' URDF, no spacing)."""
    return f"{v:.3f}" if np.isfinite(v) else "-"


def summary_table(results) -> str:
    lines = ["| robot | protocol | nominal [mm] | authors [mm] | symcal [mm] | symcal vs authors | "
             "spacing error authors / symcal [mm] | verdicts |",
             "|---|---|---|---|---|---|---|---|"]
    for robot, res in results.items():
        protos = [("70/30 split, mean of " + str(len(res["split"])) + " seeds", res["split"])]
        if "fit_on" in res:
            protos.append((f"fit on {res['fit_on']['position']}, test on the others",
                           [res["fit_on"]]))
        for label, rows in protos:
            nom, aut, sym = (_mean(rows, w, "consistency_mm") for w in ("nominal", "authors", "symcal"))
            sa, ss = _mean(rows, "authors", "spacing_mm"), _mean(rows, "symcal", "spacing_mm")
            gain = f"{100 * (sym / aut - 1):+.0f}%" if np.isfinite(aut) else "n/a"
            verdicts = ", ".join(sorted({r["verdict"] for r in rows}))
            lines.append(f"| {robot} | {label} | {nom:.3f} | {_fmt(aut)} | {sym:.3f} | {gain} | "
                         f"{_fmt(sa)} / {_fmt(ss)} | {verdicts} |")
    return "\n".join(lines)


def plot(results, path):
    plt = pyplot()
    robots = list(results)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=False)
    for ax, proto in zip(axes, ("split", "fit_on")):
        x = np.arange(len(robots))
        for k, (who, colour) in enumerate((("authors", "C1"), ("symcal", "C0"))):
            vals = []
            for r in robots:
                rows = results[r]["split"] if proto == "split" else [results[r].get("fit_on")]
                rows = [row for row in rows if row]
                vals.append(_mean(rows, who, "consistency_mm") if rows else np.nan)
            bars = ax.bar(x + (k - 0.5) * 0.38, vals, 0.38, color=colour,
                          label="authors' calibrated URDF" if who == "authors"
                          else "symcal (default solve)")
            ax.bar_label(bars, fmt="%.3f", fontsize=7, padding=2)
        ax.set_xticks(x, robots)
        ax.set_ylabel("held-out consistency RMS [mm]")
        ax.set_title("70/30 split of every socket (mean of seeds)" if proto == "split"
                     else "fit on the authors' position, test on the others", fontsize=10)
        ax.grid(True, axis="y", alpha=0.3)
        ax.set_ylim(0, ax.get_ylim()[1] * 1.12)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=2, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
