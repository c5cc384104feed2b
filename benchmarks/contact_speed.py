"""Contact-calibration speed on real data: symcal against least squares with finite differences.

The campaign is ``panda_2_clean`` of the public MUKCa data (all rows, 16
sockets, 8 spacings), the model the nominal Panda URDF imported with
``symcal urdf import`` (its base parameters and prior). Both solvers minimise
the same objective: symcal's weighted contact and spacing residuals plus the
model's prior, over the same decision vector (deviations, socket centres),
without outlier rejection.

- symcal: IPOPT on the compiled row functions (the build is timed apart).
- baseline: ``scipy.optimize.least_squares`` (trust-region reflective) with a
  2-point finite-difference Jacobian of the same residual function.

The comparison uses the model's prior as declared and a fixed contact sigma
(``prior="fixed"``), so both minimise one objective. The default solve (the
prior scales and the contact sigma chosen by the evidence, a few warm MAP
solves) is timed beside it.

Medians of several runs; the ratio is baseline time / symcal time. The goal is
20x or more.

``--terms h2`` also times the same fits with joint-error terms (``symcal solve
--nongeometric h2``: harmonics of order 2 on every joint, their compiled
derivatives) in the same run, against the geometric fit: the goal is within 2x.

``--busy`` runs a CPU-bound process beside the fits (on a 2-core machine it
holds one core) and times symcal's default fit quiet and busy in the same run,
with its single BLAS thread (``symcal.fit._threads``) and with the BLAS's own
thread count: the goal is busy within 2x of quiet.

    python benchmarks/contact_speed.py [--repeats 5] [--data DIR] [--urdf FILE] [--busy]
        [--terms h2]
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from _common import median_time
from symcal.fit.identify import Identification, SolveOptions, initial_sphere_centres
from symcal.measurements.importers.mukca import campaign_from_mukca
from symcal.robots.urdf import model_from_urdf
from symcal.analysis.selection import select_identified

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--data", default=str(SHARED / "data" / "panda_2_clean"))
    ap.add_argument("--urdf", default=str(SHARED / "urdf" / "panda.urdf"))
    ap.add_argument("--busy", action="store_true",
                    help="time the default fit beside a CPU-bound process, against quiet")
    ap.add_argument("--terms", default="h2",
                    help="joint-error terms timed against the geometric fit ('none': skip)")
    args = ap.parse_args(argv)

    model, _ = model_from_urdf(args.urdf, "ball_link")
    model, _ = select_identified(model)
    campaign, _ = campaign_from_mukca(args.data, 50.0)
    t0 = time.perf_counter()
    ident = Identification(model, campaign)
    t_build = time.perf_counter() - t0
    if args.busy:
        return busy(ident, max(args.repeats, 7))
    opts = SolveOptions(reject_outliers=False, prior="fixed", estimate_sigma_contact=False)
    t_symcal, res = median_time(lambda: ident.solve(opts), args.repeats)
    t_default, res_default = median_time(lambda: ident.solve(), args.repeats)
    print(f"{campaign.n_rows} rows ({int((campaign.kind == 'contact').sum())} contact, "
          f"{len(campaign.spacing_rows)} spacings), {ident.nid} parameters + "
          f"{3 * len(ident.groups)} socket coordinates")

    C0 = initial_sphere_centres(ident.chain, campaign)
    data = ident._data(campaign.xyz, np.ones(campaign.n_rows, bool), opts, C0)
    sd = np.array([model.prior.get(n, np.inf) for n in ident.names])
    w_prior = np.concatenate([ident.x_to_file / sd, np.zeros(ident.nx - ident.nid)])

    def residuals(x):
        r, _ = ident.evaluate(x, data)
        return np.concatenate([r["contact"].ravel(), r["spacing"], w_prior * x])

    x_sym = np.asarray(res.x)
    f_sym = 0.5 * np.sum(residuals(x_sym) ** 2)
    t_base, sol = median_time(lambda: least_squares(residuals, np.zeros(ident.nx), jac="2-point",
                                                    method="trf", xtol=1e-12, ftol=1e-12,
                                                    gtol=1e-10), max(1, args.repeats // 2))
    f_base = 0.5 * np.sum(sol.fun ** 2)
    dev = np.max(np.abs((sol.x - x_sym)[: ident.nid] * ident.x_to_file))
    print(f"{'solver':<46}{'time [s]':>10}{'objective':>14}")
    print(f"{'symcal IPOPT (compiled row functions)':<46}{t_symcal:>10.3f}{f_sym:>14.6g}"
          f"   ({res.solver['iterations']} iterations; build {t_build:.3f} s)")
    print(f"{'scipy least_squares TRF + 2-point FD':<46}{t_base:>10.3f}{f_base:>14.6g}"
          f"   ({sol.nfev} residual evaluations)")
    print(f"largest parameter difference between the two solutions: {dev:.2e} (mm or deg)")
    print(f"symcal's default solve (evidence prior, rejection): {t_default:.3f} s, "
          f"{res_default.solver['prior']['iterations']} MAP solves")
    print(f"ratio baseline / symcal: {t_base / t_symcal:.1f}x "
          f"({t_base / (t_symcal + t_build):.1f}x with the build)")
    if args.terms != "none":
        terms(model, campaign, args.terms, opts, ident, args.repeats)


def terms(model, campaign, spec, opts, geometric, repeats):
    """The same fits with joint-error terms, against the geometric ones (`geometric`, its
    Identification), timed pair by pair: each repeat times the geometric fit and then the
    one with terms, so a machine that slows down meanwhile slows both; the ratio is the
    median of the pairs' ratios."""
    from symcal.analysis.nongeometric import parse_mode, with_terms

    m = with_terms(model, parse_mode(spec))
    t0 = time.perf_counter()
    ident = Identification(m, campaign)
    build = time.perf_counter() - t0
    out = {}
    for key, o in (("fixed", opts), ("default", None)):
        pairs = []
        for _ in range(repeats):
            t_g, _ = median_time(lambda: geometric.solve(o), 1)
            t_t, r = median_time(lambda: ident.solve(o), 1)
            pairs.append((t_g, t_t))
        out[key] = (statistics.median(t for _, t in pairs),
                    statistics.median(t / g for g, t in pairs), r)
    (t_f, q_f, _), (t_d, q_d, r) = out["fixed"], out["default"]
    print(f"with joint-error terms {spec} ({len(m.terms)} terms, build {build:.1f} s), timed pair "
          f"by pair with the geometric fit ({repeats} pairs, medians): fixed-prior fit {t_f:.3f} s "
          f"({q_f:.2f}x the geometric), default fit {t_d:.3f} s ({q_d:.2f}x the geometric; "
          f"{r.solver['prior']['iterations']} MAP solves)")


def busy(ident, repeats):
    """Default fit quiet and beside a CPU-bound process, with one and with all BLAS threads."""
    import symcal.fit.identify as identify_module

    def fit():
        return ident.solve()

    def timed(limit_threads: bool) -> float:
        saved = identify_module.one_blas_thread
        if not limit_threads:
            identify_module.one_blas_thread = contextlib.nullcontext
        try:
            return median_time(fit, repeats)[0]
        finally:
            identify_module.one_blas_thread = saved

    fit()  # warm
    quiet = {k: timed(k) for k in (True, False)}
    load = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        loaded = {k: timed(k) for k in (True, False)}
    finally:
        load.kill()
        load.wait()
    print(f"{'default fit, median of ' + str(repeats):<40}{'quiet [s]':>10}{'busy [s]':>10}"
          f"{'busy / quiet':>14}")
    for k, label in ((True, "one BLAS thread (symcal)"), (False, "the BLAS's own threads")):
        print(f"{label:<40}{quiet[k]:>10.3f}{loaded[k]:>10.3f}{loaded[k] / quiet[k]:>13.2f}x")


if __name__ == "__main__":
    main()
