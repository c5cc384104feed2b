"""Figs. 10 and 12: identification error against measurement noise, point-only vs combined.

For each noise level sigma, campaigns are drawn on the same poses (the
paper's setting: 4 spheres x 50 poses at 150/200 mm, plus 10 gauge pairs for
the combined method) and solved; the mean |identified - preset| deviation of
every parameter is plotted. Point constraints alone (Fig. 10) leave the
length scale to the bounds: a2 and d4 go wrong in proportion to their nominal
size. The combined method (Fig. 12) stays at the noise level.

    python studies/fig10_fig12_noise.py [--seed 0] [--draws 10] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _common import parse, pyplot
from symcal.identify import Identification
from symcal.model import load_model
from symcal.plots import save_figure
from symcal.simulate import SimulationSettings, add_noise, simulate_campaign

SIGMAS = (0.005, 0.01, 0.02, 0.04)


def main(argv=None):
    args = parse(__doc__, argv, draws=(int, 10, "noise draws per sigma"))
    from tqdm import tqdm

    model = load_model("tx60")
    names = list(model.identified)
    out = {}
    for label, pairs in (("point only (Fig. 10)", 0), ("point + distance (Fig. 12)", 10)):
        clean, truth = simulate_campaign(model, None, SimulationSettings(
            sigma=0, sigma_z=0, n_pairs=pairs, seed=args.seed))
        ident = Identification(model, clean)
        t = np.array([truth.deviations[n] for n in names])
        rng = np.random.default_rng(args.seed + 1)
        res = {}
        for s in tqdm(SIGMAS, desc=label, leave=False):
            errs = []
            for _ in range(args.draws):
                r = ident.solve(xyz=add_noise(clean, s, 2.5 * s, rng))
                errs.append(np.abs([r.parameters[n]["deviation"] for n in names] - t))
            res[s] = np.mean(errs, axis=0)
        out[label] = {str(s): dict(zip(names, v.tolist())) for s, v in res.items()}
        worst = {s: names[int(np.argmax(v))] for s, v in res.items()}
        print(f"{label}: mean |error| a2 / d4 at sigma 0.02: {res[0.02][names.index('a2')]:.4f} / "
              f"{res[0.02][names.index('d4')]:.4f} mm; worst parameter per sigma: {worst}")
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.5), sharey=True)
    x = np.arange(len(names))
    for ax, (label, res) in zip(axes, out.items()):
        for k, s in enumerate(SIGMAS):
            v = np.array([res[str(s)][n] for n in names])
            ax.bar(x + (k - 1.5) * 0.2, np.maximum(v, 1e-7), 0.2, label=f"sigma {s} mm")
        ax.set_yscale("log")
        ax.set_xticks(x, names, rotation=90, fontsize=8)
        ax.set_title(label)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].set_ylabel("mean |identified - preset| [mm or deg]")
    axes[1].legend(fontsize=8)
    save_figure(fig, Path(args.out) / "fig10_fig12_noise.png")
    (Path(args.out) / "fig10_fig12_noise.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
