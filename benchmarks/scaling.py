"""Scaling: time and peak memory of simulate, build and the default solve for 200 to 200,000 rows.

Each size is simulated in one process and read back from its CSV, built and
solved in a fresh one, so the peak resident memory is that of the
identification alone; the memory figure is that peak minus the peak of a
process that read and solved a 40-row campaign (the interpreter, CasADi and IPOPT themselves).
The solve uses the default options (outlier rejection on, bounds on), as
``symcal solve`` does. Times are medians of several solves. The growth
factors printed at the end must stay near 10x per 10x rows (linear) or below.

    python benchmarks/scaling.py [--sizes 200,2000,20000,200000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time


def simulate_child(rows: int, path: str) -> dict:
    from symcal.measurements.campaign_csv import campaign_to_csv
    from symcal.kinematics.model_toml import load_model
    from symcal.sim.simulate import SimulationSettings, simulate_campaign

    pairs = max(1, rows // 20)
    t0 = time.perf_counter()
    campaign, _ = simulate_campaign(load_model("tx60"), None, SimulationSettings(
        poses_per_sphere=(rows - 2 * pairs) // 4, n_pairs=pairs, seed=1))
    campaign_to_csv(campaign, path)
    return {"simulate_s": time.perf_counter() - t0}


def solve_child(path: str, repeats: int) -> dict:
    from _common import median_time
    from symcal.measurements.campaign_csv import campaign_from_csv
    from symcal.fit.identify import Identification, SolveOptions
    from symcal.kinematics.model_toml import load_model

    model = load_model("tx60")
    campaign = campaign_from_csv(path, n_joints=6)
    t0 = time.perf_counter()
    ident = Identification(model, campaign)
    t_build = time.perf_counter() - t0
    opts = SolveOptions()
    t_solve, res = median_time(lambda: ident.solve(opts), repeats)
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"rows": int(campaign.n_rows), "build_s": t_build, "solve_s": t_solve,
            "iterations": res.solver["iterations"], "success": res.success,
            "verdict": res.verdict, "rejected": res.residuals["rows_rejected"],
            "peak_rss_mb": rss_kb / 1024}


def run(*args):
    out = subprocess.run([sys.executable, __file__, *map(str, args)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="200,2000,20000,200000")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--simulate-child", nargs=2, metavar=("ROWS", "CSV"), help=argparse.SUPPRESS)
    ap.add_argument("--solve-child", metavar="CSV", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.simulate_child:
        print(json.dumps(simulate_child(int(args.simulate_child[0]), args.simulate_child[1])))
        return
    if args.solve_child:
        print(json.dumps(solve_child(args.solve_child, args.repeats)))
        return
    tmp = tempfile.mkdtemp()

    def measure(n, repeats):
        path = os.path.join(tmp, f"c{n}.csv")
        sim = run("--simulate-child", n, path)
        return {**sim, **run("--solve-child", path, "--repeats", repeats)}

    base = measure(40, 1)
    print(f"baseline process (40 rows): peak RSS {base['peak_rss_mb']:.0f} MB")
    print(f"{'rows':>7}{'build [s]':>11}{'solve [s]':>11}{'iter':>6}{'memory [MB]':>13}"
          f"{'simulate [s]':>14}")
    results = []
    for n in (int(s) for s in args.sizes.split(",")):
        r = measure(n, args.repeats)
        r["memory_mb"] = max(r["peak_rss_mb"] - base["peak_rss_mb"], 0.0)
        results.append(r)
        print(f"{r['rows']:>7}{r['build_s']:>11.3f}{r['solve_s']:>11.3f}{r['iterations']:>6}"
              f"{r['memory_mb']:>13.1f}{r['simulate_s']:>14.1f}   success={r['success']} "
              f"verdict={r['verdict']!r} rejected={r['rejected']}")
    for a, b in zip(results, results[1:]):
        k = b["rows"] / a["rows"]
        print(f"{a['rows']} -> {b['rows']} rows (x{k:.0f}): solve time x{b['solve_s'] / a['solve_s']:.1f}, "
              f"build x{b['build_s'] / max(a['build_s'], 1e-9):.1f}, memory above baseline "
              f"{a['memory_mb']:.1f} -> {b['memory_mb']:.1f} MB")


if __name__ == "__main__":
    main()
