"""Monte-Carlo throughput: the runner's two processes against the serial loop, same draws.

The study is Figs. 10/12's: the paper's campaign (4 spheres x 50 poses, 10
pairs), each draw solving it at four noise levels and running the 50 gauge
moves after each solve (what the error budget's draws do). Both runs include
building the state: the serial loop builds its Identification once; the
runner's workers build theirs once each. The draws must be equal; the ratio
is serial time / runner time. Medians of several runs.

    python benchmarks/montecarlo_speed.py [--draws 40] [--repeats 3] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json

from _common import median_time
from symcal.sim.montecarlo import NoiseStudy, draw_rng, run
from symcal.sim.simulate import SimulationSettings


def serial_loop(study, n, seed):
    """The loop a study would write by hand: one state, draws in order."""
    state = study.setup()
    return [study.draw(state, k, draw_rng(seed, k)) for k in range(n)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    study = NoiseStudy("tx60", SimulationSettings(seed=0), verify=True)
    serial_loop(study, 1, 0)  # warm the compiled-function cache
    t_s, a = median_time(lambda: serial_loop(study, args.draws, 1), args.repeats)
    t_r, b = median_time(lambda: run(study, args.draws, seed=1, n_jobs=args.jobs,
                                     progress=False), args.repeats)
    same = json.loads(json.dumps(a)) == b  # the runner's results are JSON-ready
    print(f"{args.draws} draws (4 solves + 4 x 50 gauge moves each):")
    print(f"  serial loop: {t_s:.2f} s, {args.draws / t_s:.2f} draws/s")
    print(f"  runner, {args.jobs} processes: {t_r:.2f} s, {args.draws / t_r:.2f} draws/s")
    print(f"  ratio {t_s / t_r:.2f}x (goal >= 1.7x on 2 cores); same draws: {same}")


if __name__ == "__main__":
    main()
