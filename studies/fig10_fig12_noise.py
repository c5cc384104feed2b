"""Figs. 10 and 12: identification error against measurement noise, point-only vs combined.

For each noise level sigma, campaigns are drawn on the same poses (the
paper's setting: 4 spheres x 50 poses at 150/200 mm, plus 10 gauge pairs for
the combined method) and solved; the mean |identified - preset| deviation of
every parameter is plotted. Point constraints alone (Fig. 10) leave the
length scale to the bounds: a2 and d4 go wrong in proportion to their nominal
size. The combined method (Fig. 12) stays at the noise level.

Draws run through :mod:`symcal.sim.montecarlo`: ``--jobs 2`` uses two
processes, ``--resume`` continues an interrupted run from its results file,
``--scheduler tcp://HOST:PORT`` runs the draws on a dask cluster.

    python studies/fig10_fig12_noise.py [--seed 0] [--draws 10] [--jobs 2] [--resume]
        [--scheduler tcp://HOST:PORT] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _common import bars_by_unit, parse, pyplot
from symcal.kinematics.model_toml import load_model
from symcal.plots import save_figure
from symcal.sim.simulate import SimulationSettings

SIGMAS = (0.005, 0.01, 0.02, 0.04)


def main(argv=None):
    args = parse(__doc__, argv, draws=(int, 10, "noise draws per sigma"),
                 jobs=(int, 1, "worker processes (joblib; -1: every core)"),
                 results=(str, None, "JSON-lines file each draw is appended to "
                                     "(default: <out>/fig10_fig12_noise.<kind>.jsonl)"),
                 scheduler=(str, None, "tcp://HOST:PORT of a dask.distributed scheduler"),
                 resume=(bool, False, "continue the draws in the results files"))
    from symcal.sim.montecarlo import NoiseStudy, run

    model = load_model("tx60")
    names = list(model.identified)
    out = {}
    for label, pairs, tag in (("point only (Fig. 10)", 0, "point"),
                              ("point + distance (Fig. 12)", 10, "combined")):
        study = NoiseStudy("tx60", SimulationSettings(n_pairs=pairs, seed=args.seed),
                           sigmas=SIGMAS)
        path = Path(args.results.replace(".jsonl", f".{tag}.jsonl") if args.results
                    else Path(args.out) / f"fig10_fig12_noise.{tag}.jsonl")
        if path.exists() and not args.resume:
            path.unlink()  # a fresh run; --resume keeps and continues it
        draws = run(study, args.draws, seed=args.seed + 1, results=path, resume=args.resume,
                    n_jobs=args.jobs, scheduler=args.scheduler, desc=label)
        res = {s: np.mean([np.abs(d[f"{s:g}"]["error"]) for d in draws], axis=0)
               for s in SIGMAS}
        out[label] = {str(s): dict(zip(names, v.tolist())) for s, v in res.items()}
        worst = {s: names[int(np.argmax(v))] for s, v in res.items()}
        print(f"{label}: mean |error| a2 / d4 at sigma 0.02: {res[0.02][names.index('a2')]:.4f} / "
              f"{res[0.02][names.index('d4')]:.4f} mm; worst parameter per sigma: {worst}")
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(15, 8.5), gridspec_kw={"width_ratios": [1, 1.4]})
    for row, (label, res) in zip(axes, out.items()):
        bars_by_unit(row[0], row[1], names, {f"σ = {s * 1e3:g} µm": res[str(s)] for s in SIGMAS},
                     "mean |identified - preset|")
        row[0].set_title(f"{label}: lengths", fontsize=10)
        row[1].set_title(f"{label}: angles", fontsize=10)
    axes[0, 1].legend(fontsize=8, ncol=2)
    fig.suptitle("Figs. 10 and 12: identification error against centring noise "
                 f"({args.draws} draws per σ; z noise 2.5 σ)", fontsize=11)
    fig.tight_layout()
    save_figure(fig, Path(args.out) / "fig10_fig12_noise.png")
    (Path(args.out) / "fig10_fig12_noise.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
