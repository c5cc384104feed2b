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

from _common import parse, protocol_figure
from symcal.analysis.identifiability import analyze_campaign
from symcal.use.evaluate import evaluate_contacts, position_of, split_campaign
from symcal.fit.identify import Identification, SolveOptions
from symcal.measurements.importers.mukca import campaign_from_mukca
from symcal.robots.urdf import model_from_urdf
from symcal.analysis.selection import select_identified

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
#: Which nominal URDF a robot folder belongs to, by name prefix.
NOMINAL = {"panda": "panda.urdf", "iiwa": "iiwa14.urdf", "kuka": "iiwa14.urdf",
           "gen3": "gen3lite.urdf", "kinova": "gen3lite.urdf", "dinova": "gen3lite.urdf"}


def _robots_csv(folder: Path) -> dict:
    """``robots.csv`` beside the URDF folder: ``{robot: (nominal_urdf, authors_urdf)}``."""
    import csv

    table = folder.parent / "robots.csv"
    if not table.is_file():
        return {}
    with open(table, newline="") as fh:
        return {row["robot"]: (row.get("nominal_urdf") or "", row.get("authors_urdf") or "")
                for row in csv.DictReader(fh)}


def nominal_urdf(robot: str, folder: Path) -> Path | None:
    """The nominal URDF of a robot folder: from ``robots.csv`` beside `folder` where it
    names one, else ``<robot>.urdf`` in `folder`, else by name prefix."""
    named = _robots_csv(folder).get(robot, ("", ""))[0]
    if named and (folder.parent / named).is_file():
        return folder.parent / named
    if (folder / f"{robot}.urdf").is_file():
        return folder / f"{robot}.urdf"
    for prefix, name in NOMINAL.items():
        if robot.lower().startswith(prefix) and (folder / name).is_file():
            return folder / name
    return None


def authors_urdf(robot: str, folder: Path) -> Path | None:
    """The authors' calibrated URDF: from ``robots.csv`` where it has the robot, else by name."""
    table = _robots_csv(folder)
    if robot in table:
        named = table[robot][1]
        return folder.parent / named if named and (folder.parent / named).is_file() else None
    for name in (robot, robot.replace("_clean", "")):
        for p in sorted((folder / name).glob("*.urdf")) if (folder / name).is_dir() else []:
            return p
    return None


def load_robot(folder: Path, urdf_dir: Path, calibrated_dir: Path):
    """``(urdf, model, authors_path, authors, campaign, positions)`` of a robot folder: its
    nominal URDF imported with the identifiable parameters, the authors' URDF (or None), the
    contact campaign with 50 mm spacings and its plate positions; None without a nominal URDF."""
    urdf = nominal_urdf(folder.name, urdf_dir)
    if urdf is None:
        return None
    model, _ = select_identified(model_from_urdf(urdf, "ball_link")[0])
    a_path = authors_urdf(folder.name, calibrated_dir)
    authors = model_from_urdf(a_path, "ball_link")[0] if a_path else None
    campaign, _ = campaign_from_mukca(folder, 50.0)
    positions = sorted({position_of(g) for g in campaign.contact_groups})
    return urdf, model, a_path, authors, campaign, positions


def fit_position(positions) -> str:
    """The position the authors fitted on: the front (centre) one, else the first."""
    for want in ("front_center", "frontcenter", "front"):
        if want in positions:
            return want
    fronts = [p for p in positions if p.startswith("front")]
    return fronts[0] if fronts else positions[0]


#: The default of the previous release: the prior fixed at 0.4 mm / 0.25 deg (chosen by a
#: sweep over the shared robots), spacing sigma 0.05 mm, contact sigma at least 0.2 mm.
PREVIOUS = SolveOptions(prior="fixed", sigma_spacing=0.05)


def run_protocol(model, authors, train, test) -> dict:
    t0 = time.perf_counter()
    ident = Identification(model, train)
    r = ident.solve(SolveOptions())
    fit_s = time.perf_counter() - t0
    calibrated = model.with_deviations(r.deviations())
    previous = model.with_deviations(ident.solve(PREVIOUS).deviations())
    prior = r.solver.get("prior") or {}
    out = {"verdict": r.verdict, "sigma_factor": r.analysis["sigma_posterior"],
           "rejected": r.residuals["rows_rejected"], "fit_s": fit_s,
           "prior": prior.get("scale"), "sigma_contact_mm": r.solver["sigma_contact_mm"],
           "train_rows": int((train.kind == "contact").sum()),
           "test_rows": int((test.kind == "contact").sum())}
    for label, m in (("nominal", model), ("authors", authors), ("symcal", calibrated),
                     ("previous", previous)):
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
        loaded = load_robot(folder, Path(args.urdf), Path(args.calibrated))
        if loaded is None:
            print(f"{folder.name}: no nominal URDF in {args.urdf}; skipped")
            continue
        urdf, model, a_path, authors, campaign, positions = loaded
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
    lines = ["| robot | protocol | nominal [mm] | authors [mm] | previous default [mm] | "
             "symcal [mm] | symcal vs authors | spacing error authors / previous / symcal [mm] "
             "| prior sd length [mm] / angle [deg] | verdicts |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for robot, res in results.items():
        protos = [("70/30 split, mean of " + str(len(res["split"])) + " seeds", res["split"])]
        if "fit_on" in res:
            protos.append((f"fit on {res['fit_on']['position']}, test on the others",
                           [res["fit_on"]]))
        for label, rows in protos:
            nom, aut, pre, sym = (_mean(rows, w, "consistency_mm")
                                  for w in ("nominal", "authors", "previous", "symcal"))
            sa, sp, ss = (_mean(rows, w, "spacing_mm") for w in ("authors", "previous", "symcal"))
            gain = f"{100 * (sym / aut - 1):+.0f}%" if np.isfinite(aut) else "n/a"
            verdicts = ", ".join(sorted({r["verdict"] for r in rows}))
            scales = [r["prior"] for r in rows if r.get("prior")]
            sd = (f"{np.mean([p['length_mm'] for p in scales]):.2f} / "
                  f"{np.mean([p['angle_deg'] for p in scales]):.2f}") if scales else "-"
            lines.append(f"| {robot} | {label} | {nom:.3f} | {_fmt(aut)} | {pre:.3f} | "
                         f"{sym:.3f} | {gain} | {_fmt(sa)} / {_fmt(sp)} / {_fmt(ss)} | {sd} | "
                         f"{verdicts} |")
    return "\n".join(lines)


def plot(results, path):
    """Held-out consistency (top) and spacing error (bottom), both protocols."""
    robots = list(results)
    who_style = (("authors", "C1", "authors' calibrated URDF"),
                 ("previous", "0.6", "symcal, previous default (fixed prior)"),
                 ("symcal", "C0", "symcal (default: evidence prior)"))
    keys = ("consistency_mm", "spacing_mm")

    def bars(proto, row):
        out = []
        for who, colour, label in who_style:
            vals = []
            for r in robots:
                rows = results[r]["split"] if proto == "split" else [results[r].get("fit_on")]
                rows = [q for q in rows if q]
                vals.append(_mean(rows, who, keys[row]) if rows else np.nan)
            out.append((label, colour, vals))
        return out

    protocol_figure(robots, ("held-out consistency RMS [mm]", "held-out spacing error [mm]"),
                    bars, path, "no bar: no authors' URDF for that robot, or a single plate "
                    "position (no fit-on protocol)", ncol=3)


if __name__ == "__main__":
    main()
