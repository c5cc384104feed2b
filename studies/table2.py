"""Table 2: the identified TX60 compensation values, in the paper's layout.

A simulated campaign in the paper's setting, whose truth is the paper's own
Table 2, is identified; the table shows every identified deviation with its
standard deviation next to the true value it should recover (Table 2 for
joints 1-5; the tool row uses illustrative values, as the paper gives none).

    python studies/table2.py [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

from pathlib import Path

from _common import parse
from symcal.fit.identify import identify
from symcal.kinematics.model import KINDS
from symcal.kinematics.model_toml import load_model
from symcal.sim.simulate import SimulationSettings, simulate_campaign


def main(argv=None):
    args = parse(__doc__, argv)
    model = load_model("tx60")
    campaign, truth = simulate_campaign(model, None, SimulationSettings(seed=args.seed))
    r = identify(model, campaign)
    units = {"theta": "deg", "d": "mm", "a": "mm", "alpha": "deg", "beta": "deg"}
    lines = ["| joint | " + " | ".join(f"{k} ({units[k]})" for k in KINDS) + " |",
             "|---|" + "---|" * len(KINDS)]
    for j in range(1, model.n_joints + 2):
        cells = []
        for k in KINDS:
            name = f"{k}{j}"
            if name in r.parameters:
                p = r.parameters[name]
                cells.append(f"{p['deviation']:+.4f} ± {p['std']:.4f} (true {truth.deviations[name]:+.4f})")
            else:
                cells.append("–")
        if any(c != "–" for c in cells):
            lines.append(f"| {j} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    print(text)
    print(f"\nsuccess {r.success}, residual rms point {r.residuals['point_rms_mm']:.4f} mm, "
          f"distance {r.residuals['distance_rms_mm']:.4f} mm")
    (Path(args.out) / "table2.md").write_text(text + "\n")
    import json
    err = {n: p["deviation"] - truth.deviations[n] for n, p in r.parameters.items()}
    worst = max(err, key=lambda n: abs(err[n]) / r.parameters[n]["std"])
    (Path(args.out) / "table2.json").write_text(json.dumps({
        "identified": {n: p["deviation"] for n, p in r.parameters.items()},
        "std": {n: p["std"] for n, p in r.parameters.items()},
        "true": {n: truth.deviations[n] for n in r.parameters},
        "worst_error_in_std": abs(err[worst]) / r.parameters[worst]["std"], "worst": worst,
        "verdict": r.verdict}, indent=1) + "\n")


if __name__ == "__main__":
    main()
