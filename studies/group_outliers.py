"""Calibration of the group-outlier rule (symcal.fit.groups) in simulation.

A Panda (the MUKCa nominal URDF, perturbed at random) seats a ball in the sockets of
`--positions` plate positions (two sockets each, 50 mm apart, `--rows` configurations per
socket), with Gaussian seating noise of sd `--sigma` per coordinate. Two kinds of draws:

- **clean**: nothing wrong; a draw where the rule names any group is a false alarm;
- **moved**: the plate of one position slips by `--shift` mm (a random direction) halfway
  through the rows of each of its sockets; a draw is found when the rule names that
  position or one of its sockets.

The rule is run as ``symcal solve`` runs it: the default solve, which applies
:func:`symcal.fit.groups.outlying_groups` to its result and names what it leaves out in
``residuals.rejected_groups``. Writes ``group_outliers.json``
into ``--out`` and prints the detection and false-alarm rates with their binomial standard
errors. The acceptance: moved at 0.3 mm found in at least 95% of draws, false alarms in at
most 1% of clean campaigns.

    python studies/group_outliers.py [--draws 200] [--sigma 0.05,0.1] [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from symcal.analysis.selection import select_identified, synthetic_contact_campaign
from symcal.fit.groups import Z_GROUP
from symcal.fit.identify import Identification
from symcal.kinematics.chain import Chain
from symcal.robots.urdf import model_from_urdf

SHARED = Path(os.environ.get("SYMCAL_MUKCA")
              or Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca")


def draw(model, rng, sigma, positions, rows, shift):
    """One campaign (and the position that moved, or None) of a randomly perturbed arm."""
    devs = {n: rng.normal(0, 0.05 if model.is_angle(n) else 0.2) for n in model.identified}
    true = model.with_deviations(devs)
    c = synthetic_contact_campaign(true, n_positions=positions, rows=rows,
                                   seed=int(rng.integers(1 << 31)), sigma=sigma)
    if not shift:
        return c, None
    moved = f"P{int(rng.integers(1, positions + 1))}"
    d = rng.normal(size=3)
    d *= shift / np.linalg.norm(d)
    xyz = np.array(c.xyz)
    T = Chain(true).tool_pose(np.nan_to_num(c.q))
    for h in (0, 1):
        rows_h = np.flatnonzero(c.group == f"{moved}/{h}")
        late = rows_h[len(rows_h) // 2:]
        # the ball sat at socket + d: the same joints now see the socket at -d in the tool frame
        xyz[late] = np.einsum("nji,j->ni", T[late, :3, :3], -d)
    return c.with_xyz(xyz), moved


def run(model, rng, sigma, n, positions, rows, shift):
    hits = 0
    for _ in range(n):
        c, moved = draw(model, rng, sigma, positions, rows, shift)
        r = Identification(model, c).solve()  # leaves out (and names) what the rule finds
        named = r.residuals.get("rejected_groups") or []
        if moved is None:
            hits += bool(named)
        else:
            hits += any(e["name"] == moved or any(g.startswith(moved + "/") for g in e["groups"])
                        for e in named)
    p = hits / n
    return {"draws": n, "rate": p, "se": float(np.sqrt(max(p * (1 - p), 1.0 / n) / n))}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=200, help="clean campaigns per sigma")
    ap.add_argument("--moved-draws", type=int, default=100, help="moved campaigns per sigma")
    ap.add_argument("--sigma", default="0.05,0.1", help="seating noise per coordinate [mm]")
    ap.add_argument("--shift", type=float, default=0.3, help="the plate's slip [mm]")
    ap.add_argument("--positions", type=int, default=6)
    ap.add_argument("--rows", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="paper_figures")
    args = ap.parse_args(argv)
    model, _ = model_from_urdf(SHARED / "urdf" / "panda.urdf", "ball_link")
    model, _ = select_identified(model)
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    rows = []
    for sigma in (float(s) for s in args.sigma.split(",")):
        clean = run(model, rng, sigma, args.draws, args.positions, args.rows, 0.0)
        moved = run(model, rng, sigma, args.moved_draws, args.positions, args.rows, args.shift)
        rows.append({"sigma_mm": sigma, "false_alarm": clean, "found": moved})
        print(f"sigma {sigma:.3g} mm: moved plate ({args.shift} mm) found in "
              f"{moved['rate']:.1%} ± {moved['se']:.1%} of {moved['draws']} draws; false alarm "
              f"in {clean['rate']:.1%} ± {clean['se']:.1%} of {clean['draws']} clean campaigns",
              flush=True)
    out = {"z_group": Z_GROUP, "shift_mm": args.shift, "positions": args.positions,
           "rows_per_socket": args.rows, "seed": args.seed, "rows": rows,
           "time_s": time.time() - t0}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "group_outliers.json").write_text(json.dumps(out, indent=2) + "\n")
    return out


if __name__ == "__main__":
    main()
