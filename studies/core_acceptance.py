"""The core pipeline's figures: recovery, uncertainty, Monte Carlo, verification, point-only.

Prints every acceptance figure of the core pipeline and of the covariance
analysis, and writes them as JSON to ``--out``.

    MPLBACKEND=Agg python studies/core_acceptance.py [--seed 0] [--draws 200] [--out paper_figures]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from _common import parse

from symcal.analysis.identifiability import AnalysisSettings, analyze_campaign
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import load_model
from symcal.sim.simulate import SimulationSettings, add_noise, simulate_campaign
from symcal.use.verify import verify_parameters


def main(argv=None):
    args = parse(__doc__, argv, draws=(int, 200, "Monte Carlo draws"))
    from tqdm import tqdm

    model = load_model("tx60")
    out = {}
    # 1. Noise-free recovery.
    clean, truth = simulate_campaign(model, None, SimulationSettings(sigma=0, sigma_z=0,
                                                                     seed=args.seed))
    ident = Identification(model, clean)
    r = ident.solve()
    dev_err = max(abs(r.deviations()[k] - truth.deviations[k]) for k in truth.deviations)
    sph_err = max(np.linalg.norm(np.array(r.spheres[g]) - truth.spheres[g]) for g in truth.spheres)
    print(f"[noise-free] {clean.n_rows} rows: max |deviation error| {dev_err:.2e} (mm or deg), "
          f"max sphere error {sph_err:.2e} mm, success {r.success}")
    out["noise_free"] = {"max_deviation_error": dev_err, "max_sphere_error_mm": sph_err}

    # 2. Paper setting, one campaign.
    noisy = clean.with_xyz(add_noise(clean, 0.02, 0.05, np.random.default_rng(args.seed)))
    rn = ident.solve(xyz=noisy.xyz)
    z = {k: (rn.parameters[k]["deviation"] - truth.deviations[k]) / rn.parameters[k]["std"]
         for k in rn.parameters}
    print(f"[sigma 0.02] max |error / std| = {max(abs(v) for v in z.values()):.2f} "
          f"({max(z, key=lambda k: abs(z[k]))}); all within 4 std: {all(abs(v) <= 4 for v in z.values())}")
    out["paper_setting_z"] = z

    # 3. Monte Carlo on the same poses; reported std (core) and predicted std (analysis).
    pred = analyze_campaign(model, clean, settings=AnalysisSettings(sigma=0.02))["std"]
    rng = np.random.default_rng(args.seed + 100)
    devs, stds, fails = [], [], 0
    for _ in tqdm(range(args.draws), desc="Monte Carlo", unit="solve"):
        rr = ident.solve(xyz=add_noise(clean, 0.02, 0.05, rng))
        fails += not rr.success
        devs.append([rr.parameters[n]["deviation"] for n in ident.names])
        stds.append([rr.parameters[n]["std"] for n in ident.names])
    spread = np.std(devs, axis=0, ddof=1)
    reported = np.median(stds, axis=0)
    print(f"[Monte Carlo] {args.draws} draws, {fails} not converged")
    print(f"{'parameter':<10}{'MC spread':>11}{'reported':>10}{'ratio':>7}{'predicted':>11}{'ratio':>7}")
    rows = {}
    for k, n in enumerate(ident.names):
        rows[n] = {"spread": spread[k], "reported": reported[k], "predicted": pred[n]}
        print(f"{n:<10}{spread[k]:>11.5f}{reported[k]:>10.5f}{reported[k] / spread[k]:>7.3f}"
              f"{pred[n]:>11.5f}{pred[n] / spread[k]:>7.3f}")
    rr_ = reported / spread
    pr_ = np.array([pred[n] for n in ident.names]) / spread
    print(f"reported/spread in [{rr_.min():.3f}, {rr_.max():.3f}] (within 25%: {np.all(abs(rr_ - 1) <= 0.25)}); "
          f"predicted/spread in [{pr_.min():.3f}, {pr_.max():.3f}] (within 15%: {np.all(abs(pr_ - 1) <= 0.15)})")
    out["monte_carlo"] = rows

    # 4. Verification before / after.
    p_true = truth.parameters(model)
    before = verify_parameters(model, model.nominal_vector(), p_true)
    after = verify_parameters(model, model.with_deviations(rn.deviations()).nominal_vector(), p_true)
    for key in ("gauge", "configuration"):
        print(f"[verify] {key}: mean {before[key]['mean_mm']:.4f} -> {after[key]['mean_mm']:.4f} mm, "
              f"max {before[key]['max_mm']:.4f} -> {after[key]['max_mm']:.4f} mm")
    out["verify"] = {"before": {k: {s: v[s] for s in ('mean_mm', 'max_mm')} for k, v in before.items()},
                     "after": {k: {s: v[s] for s in ('mean_mm', 'max_mm')} for k, v in after.items()}}

    # 5. Point-only campaign.
    po, pt = simulate_campaign(model, None, SimulationSettings(n_pairs=0, seed=args.seed))
    ipo = Identification(model, po)
    rb = ipo.solve()
    ru = ipo.solve(SolveOptions(bounded=False))
    at = [n for n, p in rb.parameters.items() if p["at_bound"]]
    print(f"[point-only, bounded] success {rb.success}; at bound: {', '.join(at) or 'none'}; "
          f"a2 {rb.parameters['a2']['deviation']:+.3f}, d4 {rb.parameters['d4']['deviation']:+.3f} mm "
          f"(true {pt.deviations['a2']:+.3f}, {pt.deviations['d4']:+.3f}); warnings:")
    for w in rb.warnings:
        print(f"    {w}")
    print(f"[point-only, --no-bounds] success {ru.success} ({ru.status}); a2 "
          f"{ru.parameters['a2']['identified']:.3f} mm, d4 {ru.parameters['d4']['identified']:.3f} mm "
          f"identified (nominal 290, 310): the Fig. 8 collapse")
    out["point_only"] = {"bounded_at_bound": at, "unbounded_a2": ru.parameters["a2"]["identified"],
                         "unbounded_d4": ru.parameters["d4"]["identified"],
                         "unbounded_status": ru.status}
    d = Path(args.out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "core_acceptance.json").write_text(json.dumps(out, indent=2, default=float))


if __name__ == "__main__":
    main()
