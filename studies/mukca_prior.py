"""How wide a prior should an imported arm get? The evidence against fixed priors, robot left out.

An imported model carries a Gaussian prior on the arm's deviations: one sd for
the lengths (a, d, mm) and one for the angles (theta, alpha, beta, deg); none
on the tool offsets. symcal's default (``--prior evidence``) chooses both sds
from the fit's own data (empirical Bayes, :mod:`symcal.fit.evidence`): nothing is
tuned on a robot. The alternative is a fixed pair chosen on the robots at
hand, as the previous release did (0.4 mm / 0.25 deg).

For every robot folder under ``--data`` with two or more plate positions,
this fits on each single position and scores the others, on both criteria:
held-out consistency RMS and held-out spacing error [mm]. Each fixed pair of
``--priors`` and the evidence are scored on the same folds. Then
**leave one robot out**: for each robot, the fixed pair with the best mean
consistency over the *other* robots is chosen and scored on it, as a
constant tuned on the arms at hand would be on a new arm. The table shows,
per robot, that choice and the evidence side by side.

Writes ``mukca_prior.json`` and ``mukca_prior.md`` into ``--out``.

    python studies/mukca_prior.py [--data ../shared/data/mukca/data]
        [--urdf ../shared/data/mukca/urdf] [--priors 0.8/0.4,0.4/0.25,...] [--out paper_figures]
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from _common import parse
from mukca_holdout import SHARED, nominal_urdf
from symcal.use.evaluate import evaluate_contacts, position_of, split_campaign
from symcal.fit.identify import Identification, SolveOptions
from symcal.measurements.importers.mukca import campaign_from_mukca
from symcal.robots.urdf import model_from_urdf
from symcal.analysis.selection import select_identified

PRIORS = "2/1.25,0.8/0.4,0.6/0.3,0.4/0.25,0.3/0.2,0.2/0.15"


def fold_scores(model, campaign, prior) -> list:
    """``[(consistency, spacing error)]`` [mm] of each single-position fit.

    `prior` is ``"evidence"`` or a ``(length, angle)`` pair held fixed.
    """
    if prior == "evidence":
        m, opts = model, SolveOptions()
    else:
        length, angle = prior
        m = replace(model, prior={n: angle if model.is_angle(n) else length for n in model.prior})
        opts = SolveOptions(prior="fixed")
    out = []
    for p in sorted({position_of(g) for g in campaign.contact_groups}):
        train, test = split_campaign(campaign, fit_on=p)
        r = Identification(m, train).solve(opts)
        e = evaluate_contacts(m.with_deviations(r.deviations()), test)
        out.append((e["consistency_rms_mm"], e["spacing_mean_mm"]))
    return out


def main(argv=None):
    args = parse(__doc__, argv, data=(str, str(SHARED / "data"), "robot folders"),
                 urdf=(str, str(SHARED / "urdf"), "nominal URDFs"),
                 priors=(str, PRIORS, "fixed length/angle pairs [mm/deg], comma separated"))
    t0 = time.perf_counter()
    grid = [tuple(float(x) for x in p.split("/")) for p in args.priors.split(",")]
    keys = [f"{L:g}/{A:g}" for L, A in grid]
    robots = {}
    for folder in sorted(p for p in Path(args.data).iterdir() if p.is_dir()):
        urdf = nominal_urdf(folder.name, Path(args.urdf))
        campaign, _ = campaign_from_mukca(folder, 50.0)
        if urdf is None or len({position_of(g) for g in campaign.contact_groups}) < 2:
            continue
        model, _ = select_identified(model_from_urdf(urdf, "ball_link")[0])
        scores = {k: fold_scores(model, campaign, pr) for k, pr in zip(keys, grid)}
        scores["evidence"] = fold_scores(model, campaign, "evidence")
        robots[folder.name] = {k: np.mean(v, axis=0).tolist() for k, v in scores.items()}
        print(f"{folder.name}: done", flush=True)
    names = list(robots)
    loro = {}
    for held in names:
        others = [r for r in names if r != held]
        chosen = min(keys, key=lambda k: np.mean([robots[r][k][0] for r in others]))
        loro[held] = {"chosen": chosen, "fixed": robots[held][chosen],
                      "evidence": robots[held]["evidence"]}
    lines = ["Fit on one plate position, scored on the others (mean over the positions of each "
             "robot): held-out consistency RMS / spacing error [mm].", "",
             "| prior sd length [mm] / angle [deg] | " + " | ".join(names) + " | mean |",
             "|---|" + "---|" * (len(names) + 1)]
    for k in keys + ["evidence"]:
        cells = [f"{robots[r][k][0]:.4f} / {robots[r][k][1]:.3f}" for r in names]
        mc = np.mean([robots[r][k][0] for r in names])
        ms = np.mean([robots[r][k][1] for r in names])
        label = "evidence (default)" if k == "evidence" else k
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {mc:.4f} / {ms:.3f} |")
    lines += ["", "Leave one robot out: the fixed pair with the best mean consistency on the "
              "other robots, scored on the robot left out, against the evidence "
              "(consistency / spacing error [mm]).", "",
              "| robot left out | pair chosen on the others | fixed, chosen | evidence |",
              "|---|---|---|---|"]
    for r, v in loro.items():
        lines.append(f"| {r} | {v['chosen']} | {v['fixed'][0]:.4f} / {v['fixed'][1]:.3f} | "
                     f"{v['evidence'][0]:.4f} / {v['evidence'][1]:.3f} |")
    fc = np.mean([v["fixed"][0] for v in loro.values()])
    fs = np.mean([v["fixed"][1] for v in loro.values()])
    ec = np.mean([v["evidence"][0] for v in loro.values()])
    es = np.mean([v["evidence"][1] for v in loro.values()])
    lines.append(f"| mean | | {fc:.4f} / {fs:.3f} | {ec:.4f} / {es:.3f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    (out / "mukca_prior.md").write_text(text)
    (out / "mukca_prior.json").write_text(json.dumps(
        {"folds": robots, "loro": loro, "grid": keys,
         "loro_mean": {"fixed": [fc, fs], "evidence": [ec, es]},
         "runtime_s": time.perf_counter() - t0}, indent=1) + "\n")
    return robots


if __name__ == "__main__":
    main()
