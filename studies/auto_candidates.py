"""``--nongeometric auto`` on every robot of shared/: fitted on all rows and on one position.

For every robot folder: the verdict of the model ``auto`` returns, the terms it
kept, the largest std of a kept term against its prior's size, and what was no
candidate (rank deficient, not calibrated, or terms the data do not determine).

Writes ``auto_candidates.json`` and ``auto_candidates.md`` into ``--out``.

    python studies/auto_candidates.py [--only panda_3] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

from mukca_holdout import SHARED, fit_position, load_robot
from symcal.analysis.nongeometric import HARMONIC_PRIOR_DEG, COMPLIANCE_PRIOR_DEG_PER_NM
from symcal.analysis.nongeometric import solve_nongeometric
from symcal.fit.identify import SolveOptions
from symcal.kinematics.model import parse_term
from symcal.use.evaluate import split_campaign


def run(model, campaign) -> dict:
    m, r = solve_nongeometric(model, campaign, SolveOptions(), "auto")
    info = r.solver["nongeometric"]
    worst = 0.0
    for name in m.terms:
        t = parse_term(name)
        size = COMPLIANCE_PRIOR_DEG_PER_NM if t[1] == "g" else HARMONIC_PRIOR_DEG
        std = r.parameters[name]["std"]
        worst = max(worst, float("inf") if std is None else std / size)
    return {"chosen": info["chosen"], "verdict": r.verdict, "n_terms": len(m.terms),
            "worst_std_over_prior": worst,
            "excluded": [f"{c['terms']}: {c['excluded']}" for c in info["candidates"]
                         if c.get("excluded")],
            "reason": info["reason"]}


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="")
    ap.add_argument("--seed", type=int, default=0, help="unused (no randomness)")
    ap.add_argument("--out", default="paper_figures")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for folder in sorted(p for p in (SHARED / "data").iterdir() if p.is_dir()):
        if args.only not in folder.name:
            continue
        _, model, _, _, campaign, positions = load_robot(folder, SHARED / "urdf",
                                                         SHARED / "calibrated_urdf")
        fit = fit_position(positions)
        one, _ = split_campaign(campaign, fit_on=fit) if len(positions) > 1 else (campaign, None)
        results[folder.name] = {"all rows": run(model, campaign), f"position {fit}": run(model, one)}
        for k, v in results[folder.name].items():
            print(f"{folder.name}, {k}: {v['chosen']} ({v['n_terms']} terms), {v['verdict']}, "
                  f"largest kept std / prior {v['worst_std_over_prior']:.2f}; "
                  f"no candidate: {v['excluded'] or 'none'}", flush=True)
    lines = ["| robot | fitted on | auto's choice | terms | verdict | largest kept std / prior "
             "| no candidate |", "|---|---|---|---|---|---|---|"]
    for robot, rows in results.items():
        for k, v in rows.items():
            lines.append(f"| {robot} | {k} | {v['chosen']} | {v['n_terms']} | {v['verdict']} | "
                         f"{v['worst_std_over_prior']:.2f} | {'; '.join(v['excluded']) or '-'} |")
    text = "\n".join(lines)
    print(text)
    (out / "auto_candidates.md").write_text(text + "\n")
    (out / "auto_candidates.json").write_text(json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main()
