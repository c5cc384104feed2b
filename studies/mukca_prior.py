"""How wide a prior should an imported arm get? Cross-validation over single plate positions.

An imported model carries a Gaussian prior on the arm's deviations (``sd``
``length`` mm on a and d, ``angle`` deg on theta, alpha and beta; none on the
tool offsets). With many plate positions the data decide and the prior hardly
matters; fitted on one plate position, the prior decides how the arm
extrapolates to the others. For every robot folder under ``--data`` and every
plate position, this fits on that position alone and scores the consistency
RMS on all the other positions, for each prior in ``--priors``.

The landscape is flat: on the four Pandas of ``shared/`` the means span 3%,
and every prior is within 1.6 paired standard errors of the best. Tighter
priors do better on three robots and worse on panda_6. The default of
``symcal urdf import`` (``symcal.urdf.PRIOR_LENGTH_MM`` and
``PRIOR_ANGLE_DEG``, 0.4 mm / 0.25 deg) follows the cross-validation from
the 0.6 mm / 0.3 deg spread of the authors' own calibrated URDFs as far as
no robot's fit on the authors' position gets worse than the authors' URDF:
at 0.3 / 0.2 panda_6 does, and at 0.4 / 0.2 panda_4 (a robot of the public
set that ``shared/`` does not hold) does.

Writes ``mukca_prior.json`` and ``mukca_prior.md`` into ``--out``.

    python studies/mukca_prior.py [--data ../shared/data/mukca/data]
        [--urdf ../shared/data/mukca/urdf] [--priors 0.6/0.3,0.4/0.25,...] [--out paper_figures]
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from _common import parse
from mukca_holdout import SHARED, nominal_urdf
from symcal.evaluate import evaluate_contacts, position_of, split_campaign
from symcal.identify import Identification
from symcal.importers.mukca import campaign_from_mukca
from symcal.urdf import PRIOR_ANGLE_DEG, PRIOR_LENGTH_MM, model_from_urdf, select_identified

PRIORS = "0.8/0.4,0.6/0.3,0.5/0.25,0.4/0.3,0.4/0.25,0.4/0.2,0.3/0.2,0.2/0.15"


def fold_scores(model, campaign, length: float, angle: float) -> list:
    """Held-out consistency [mm] of each single-position fit, with prior (length, angle)."""
    m = replace(model, prior={n: angle if model.is_angle(n) else length for n in model.prior})
    out = []
    for p in sorted({position_of(g) for g in campaign.contact_groups}):
        train, test = split_campaign(campaign, fit_on=p)
        r = Identification(m, train).solve()
        out.append(evaluate_contacts(m.with_deviations(r.deviations()), test)["consistency_rms_mm"])
    return out


def main(argv=None):
    args = parse(__doc__, argv, data=(str, str(SHARED / "data"), "robot folders"),
                 urdf=(str, str(SHARED / "urdf"), "nominal URDFs"),
                 priors=(str, PRIORS, "length/angle pairs [mm/deg], comma separated"))
    t0 = time.perf_counter()
    priors = [tuple(float(x) for x in p.split("/")) for p in args.priors.split(",")]
    robots = {}
    for folder in sorted(p for p in Path(args.data).iterdir() if p.is_dir()):
        urdf = nominal_urdf(folder.name, Path(args.urdf))
        campaign, _ = campaign_from_mukca(folder, 50.0)
        if urdf is None or len({position_of(g) for g in campaign.contact_groups}) < 2:
            continue
        model, _ = select_identified(model_from_urdf(urdf, "ball_link")[0])
        robots[folder.name] = {f"{L:g}/{A:g}": fold_scores(model, campaign, L, A)
                               for L, A in priors}
        print(f"{folder.name}: done", flush=True)
    keys = [f"{L:g}/{A:g}" for L, A in priors]
    mean = {k: float(np.mean([np.mean(r[k]) for r in robots.values()])) for k in keys}
    best = min(mean, key=mean.get)
    default = f"{PRIOR_LENGTH_MM:g}/{PRIOR_ANGLE_DEG:g}"
    # paired over the folds: how far each prior is from the best, and its standard error
    diff = {k: np.concatenate([np.subtract(r[k], r[best]) for r in robots.values()]) for k in keys}
    se = {k: float(np.std(d, ddof=1) / np.sqrt(len(d))) for k, d in diff.items()}
    lines = ["Held-out consistency RMS [mm], fit on one plate position, scored on the others; "
             "mean over the folds (one per position) of each robot. The last column: the "
             "difference to the best prior, paired over all folds, and its standard error.", "",
             "| prior sd length [mm] / angle [deg] | " + " | ".join(robots)
             + " | mean | vs best [µm] |",
             "|---|" + "---|" * (len(robots) + 2)]
    for k in keys:
        mark = " (default)" if k == default else ""
        lines.append(f"| {k}{mark} | " + " | ".join(f"{np.mean(r[k]):.4f}" for r in robots.values())
                     + f" | {mean[k]:.4f} | {diff[k].mean() * 1e3:+.1f} ± {se[k] * 1e3:.1f} |")
    lines += ["", f"Smallest mean: {best}. The default of `symcal urdf import` is {default}."]
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    (out / "mukca_prior.md").write_text(text)
    (out / "mukca_prior.json").write_text(json.dumps(
        {"folds": robots, "mean": mean, "best": best, "default": default,
         "vs_best_mm": {k: float(diff[k].mean()) for k in keys}, "se_mm": se,
         "runtime_s": time.perf_counter() - t0}, indent=1) + "\n")
    return mean


if __name__ == "__main__":
    main()
