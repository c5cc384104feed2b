r"""Calibration of the group-outlier rule (symcal.fit.groups) in simulation.

A Panda (the MUKCa nominal URDF, perturbed at random) seats a ball in the sockets of
`--positions` plate positions (two sockets each, 50 mm apart, `--rows` configurations per
socket), with Gaussian seating noise of sd `--sigma` per coordinate. To be as hard as the
real robots, every campaign also carries **model error**, from an engine independent of
symcal's, added to the angle the encoder records: half of it (by variance in the joint
angles; `--coupled`) gear errors ``sum_k a_jk sin(k q_j + phi_jk)`` that follow each joint's
own angle (orders 1..3), the other half errors ``b_ij sin(q_i - q_j + psi_ij)`` that follow
the other joints' angles, which no joint-error term of symcal's models. The level is
``--model-error`` (the geometric fit's residual RMS from it alone, about; each campaign
draws it log-uniformly within a factor 2). And the rows of a socket are in the order a
hand-guided arm records them: a nearest-neighbour walk through the configurations, so the
model error drifts in recording order as on the real robots.

Draws:

- **clean**: nothing wrong; a draw where the rule names any group is a false alarm;
- **moved**: the plate of one position slips by `--shift` mm (a random direction) halfway
  through the rows of each of its sockets; a draw is found when the rule names that
  position or one of its sockets;
- with `--checks`: a position measured with **another tool** (the ball 0.5 mm off in the
  tool frame), and a socket **mislabelled** (its second half recorded in the other socket
  of its position), found when the rule names them.

Each draw is solved and judged as ``symcal solve`` does it (robust rounds included; the
groups judged at the fit with joint-error terms, the leading suspect's scatter at a fit
without it), and the largest scatter and shift
scores, of all groups and positions and of what is wrong, are kept
(:func:`symcal.fit.groups.unit_scores`), so the rates of any threshold pair can be read
from the JSON (``--rates FILE --z-group Z --z-shift Z``); the rule's own thresholds
(``Z_GROUP`` for the scatter, ``Z_SHIFT`` for the shift) give the printed rates, with their
binomial standard errors. The acceptance: moved at 0.3 mm found in at least 95% of draws,
false alarms in at most 1% of clean campaigns. Writes ``group_outliers.json`` (or
``group_outliers_seedN.json``, or ``--name``) into ``--out``.

The figures in docs/howto/trust.md came from (seed 0 chose the thresholds; seeds 1 and 2
were run after, at those thresholds)::

    python studies/group_outliers.py --draws 300 --moved-draws 60 --sigma 0.05,0.1 --seed 0
    python studies/group_outliers.py --draws 250 --moved-draws 40 --sigma 0.1,0.05 \
        --checks --seed 1
    python studies/group_outliers.py --draws 150 --moved-draws 60 --sigma 0.05,0.1 \
        --model-error 0 --seed 2

    python studies/group_outliers.py --real     # the rule on every real robot of shared/

    python studies/group_outliers.py [--draws 300] [--moved-draws 60] [--sigma 0.05,0.1]
        [--model-error 0.15] [--coupled 0.5] [--checks] [--seed 0] [--out paper_figures]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from symcal.analysis.selection import select_identified, synthetic_contact_campaign
from symcal.fit.groups import Z_GROUP, Z_SHIFT, unit_scores
from symcal.fit.identify import Identification
from symcal.kinematics.chain import Chain
from symcal.robots.urdf import model_from_urdf

SHARED = Path(os.environ.get("SYMCAL_MUKCA")
              or Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca")
#: joint-error amplitude sd [deg] per mm of model error (own-angle gear errors only: the
#: median geometric residual of 16 draws at no seating noise was 0.104 mm at 0.1 mm; with
#: the coupled half, 0.128 mm at 0.15 mm over 10 draws, and 0.074 mm at the fit with
#: compliance+h2 terms)
DEG_PER_MM = 0.1
#: The share of the model error's variance (in the joint angles) that follows the other
#: joints' angles (:func:`gear_error`'s `coupled`), out of reach of any joint-error term.
COUPLED = 0.5


def gear_error(q, amp, coupled=None):
    """The joint angle error [deg], shape like `q` (n, joints): ``amp`` is (joints, 3, 2):
    amplitude [deg] and phase [rad] of orders 1..3 of each joint's own angle (what symcal's
    harmonic terms model, up to their order); ``coupled`` (joints, joints, 2), optional:
    amplitude [deg] and phase of ``sin(q_i - q_j + phase)``, an error of joint ``j`` that
    follows the other joints' angles ``i`` (a load or a cable that pulls with the
    configuration), which no joint-error term of symcal's models."""
    k = np.arange(1, 4)
    ang = np.radians(q)[:, :, None] * k + amp[None, :, :, 1]
    out = np.sum(amp[None, :, :, 0] * np.sin(ang), 2)
    if coupled is not None:
        r = np.radians(q)
        cross = r[:, :, None] - r[:, None, :] + coupled[None, :, :, 1]  # [n, i, j]
        out = out + np.sum(coupled[None, :, :, 0] * np.sin(cross), 1)
    return out


def walk(q, rng):
    """A nearest-neighbour order through configurations `q` (rows), from a random start."""
    left = list(range(len(q)))
    order = [left.pop(int(rng.integers(len(left))))]
    scale = np.std(q, 0) + 1e-9
    while left:
        d = np.sum(((q[left] - q[order[-1]]) / scale) ** 2, 1)
        order.append(left.pop(int(np.argmin(d))))
    return np.array(order)


def draw(model, rng, sigma, positions, rows, model_error, kind="clean", shift=0.3,
         coupled=COUPLED):
    """One campaign and the name of what is wrong in it (None when clean)."""
    devs = {n: rng.normal(0, 0.05 if model.is_angle(n) else 0.2) for n in model.identified}
    true = model.with_deviations(devs)
    c = synthetic_contact_campaign(true, n_positions=positions, rows=rows,
                                   seed=int(rng.integers(1 << 31)), sigma=sigma)
    q = np.array(c.q)
    for g in dict.fromkeys(c.group[c.kind == "contact"]):  # the order a hand guides it in
        r = np.flatnonzero(c.group == g)
        q[r] = q[r][walk(q[r], rng)]
    T = Chain(true).tool_pose(np.nan_to_num(q))
    level = model_error * np.exp(rng.uniform(np.log(0.5), np.log(2.0)))
    nj = model.n_joints
    amp = np.stack([rng.normal(0, DEG_PER_MM * level * np.sqrt(1 - coupled), (nj, 3)),
                    rng.uniform(0, 2 * np.pi, (nj, 3))], -1)
    # the coupled part: (joints - 1) terms a joint instead of 3, the same variance in all
    cpl = np.stack([rng.normal(0, DEG_PER_MM * level * np.sqrt(coupled * 3 / max(nj - 1, 1)),
                               (nj, nj)) * (1 - np.eye(nj)),
                    rng.uniform(0, 2 * np.pi, (nj, nj))], -1)
    ok = c.kind == "contact"
    rec = q.copy()
    for _ in range(4):  # the encoder reads rec where the joint is at rec + error(rec) = q
        rec[ok] = q[ok] - gear_error(rec[ok], amp, cpl)
    xyz = np.array(c.xyz)
    wrong = None
    if kind != "clean":
        wrong = f"P{int(rng.integers(1, positions + 1))}"
        s = [np.flatnonzero(c.group == f"{wrong}/{h}") for h in (0, 1)]
        if kind == "moved":
            d = rng.normal(size=3)
            d *= shift / np.linalg.norm(d)
            for r in s:  # the ball sat at socket + d: the same joints see the socket at -d
                late = r[len(r) // 2:]
                xyz[late] = np.einsum("nji,j->ni", T[late, :3, :3], -d)
        elif kind == "tool":
            d = rng.normal(size=3)
            xyz[np.concatenate(s)] = 0.5 * d / np.linalg.norm(d)
        elif kind == "mislabelled":  # the second half of socket 0 was recorded in socket 1
            late = s[0][len(s[0]) // 2:]
            n = min(len(late), len(s[1]))
            rec[late[:n]], xyz[late[:n]] = rec[s[1][:n]], xyz[s[1][:n]]
            wrong = f"{wrong}/0"
    from symcal.measurements.campaign import Campaign
    c = Campaign(c.kind, c.group, rec, xyz, c.length, c.line, c.source)
    return c, wrong


def scores(model, c):
    """The solve's first result (the group rule not applied: `xyz` given) and every unit's
    scores as ``symcal solve`` judges them (at the fit with joint-error terms, the leading
    suspect's scatter at a fit without it)."""
    ident = Identification(model, c)
    r = ident.solve(xyz=c.xyz)
    judge, first = ident.group_judge(r)

    def refit(groups):
        again = judge.refit_without(groups)
        return again if again.success else None

    return r, unit_scores(judge.model, first, c, refit)["units"]


def is_wrong(u, wrong) -> bool:
    """Whether unit `u` is what is wrong (`wrong`: a position or a socket), or part of it."""
    return wrong is not None and (u["name"] in (wrong, wrong.split("/")[0])
                                  or wrong in u["groups"] or u["name"].startswith(wrong + "/"))


def record(units, wrong) -> dict:
    """The largest scatter and shift scores of the draw's units (``zv``, ``zs``), and of the
    units that are what is wrong (``zv_wrong``, ``zs_wrong``): the rule at ``(Z_GROUP,
    Z_SHIFT)`` names something iff ``zv > Z_GROUP or zs > Z_SHIFT``, and what is wrong iff
    the same holds of the ``_wrong`` pair, so the JSON gives the rates of any thresholds."""
    def top(us, key):
        return max([round(u[key], 3) for u in us if np.isfinite(u[key])], default=None)
    mine = [u for u in units if is_wrong(u, wrong)]
    return {"wrong": wrong, "zv": top(units, "z_scatter"), "zs": top(units, "z_shift"),
            "zv_wrong": top(mine, "z_scatter"), "zs_wrong": top(mine, "z_shift")}


def found(rec, zv=Z_GROUP, zs=Z_SHIFT) -> bool:
    """Whether the rule at (zv, zs) names what is wrong in the draw (when clean: anything)."""
    a, b = ("zv", "zs") if rec["wrong"] is None else ("zv_wrong", "zs_wrong")
    return (rec[a] is not None and rec[a] > zv) or (rec[b] is not None and rec[b] > zs)


def rate(hits):
    p = float(np.mean(hits)) if hits else float("nan")
    n = max(len(hits), 1)
    return {"draws": len(hits), "rate": p, "se": float(np.sqrt(max(p * (1 - p), 1.0 / n) / n))}


def run(model, rng, sigma, n, args, kind):
    out = []
    for _ in range(n):
        c, wrong = draw(model, rng, sigma, args.positions, args.rows, args.model_error, kind,
                        args.shift, args.coupled)
        r, units = scores(model, c)
        if r.success:
            rec = record(units, wrong)
            out.append({**rec, "rms_mm": r.residuals["contact_rms_mm"]})
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=300, help="clean campaigns per sigma")
    ap.add_argument("--moved-draws", type=int, default=60, help="moved campaigns per sigma")
    ap.add_argument("--sigma", default="0.05,0.1", help="seating noise per coordinate [mm]")
    ap.add_argument("--shift", type=float, default=0.3, help="the plate's slip [mm]")
    ap.add_argument("--model-error", type=float, default=0.15,
                    help="RMS of the unabsorbed gear errors' residual [mm]; 0: none")
    ap.add_argument("--coupled", type=float, default=COUPLED,
                    help="the share of the model error that follows the other joints' angles")
    ap.add_argument("--checks", action="store_true", help="also another tool, mislabelled")
    ap.add_argument("--positions", type=int, default=6)
    ap.add_argument("--rows", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="paper_figures")
    ap.add_argument("--rates", metavar="JSON",
                    help="print the rates of a written JSON at --z-group, --z-shift; no draws")
    ap.add_argument("--z-group", type=float, default=Z_GROUP)
    ap.add_argument("--z-shift", type=float, default=Z_SHIFT)
    ap.add_argument("--name", help="the JSON's file name (default group_outliers[_seedN].json)")
    ap.add_argument("--real", action="store_true",
                    help="print the rule's scores on every real robot of shared/ (robots.csv); "
                         "no draws")
    args = ap.parse_args(argv)
    if args.real:
        return real_table()
    if args.rates:
        return print_rates(json.loads(Path(args.rates).read_text()), args.z_group, args.z_shift)
    model, _ = model_from_urdf(SHARED / "urdf" / "panda.urdf", "ball_link")
    model, _ = select_identified(model)
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    rows = []
    kinds = ["clean", "moved"] + (["tool", "mislabelled"] if args.checks else [])
    for sigma in (float(s) for s in args.sigma.split(",")):
        row = {"sigma_mm": sigma}
        for kind in kinds:
            n = args.draws if kind == "clean" else args.moved_draws
            draws = run(model, rng, sigma, n, args, kind)
            row[kind] = {**rate([found(d) for d in draws]), "draws_detail": draws}
        rows.append(row)
        write(args, rows, t0)
        print(f"sigma {sigma:.3g} mm, model error {args.model_error:.3g} mm: " + "; ".join(
            f"{k} {'false alarm' if k == 'clean' else 'found'} {row[k]['rate']:.1%} "
            f"± {row[k]['se']:.1%} of {row[k]['draws']}" for k in kinds), flush=True)
    return write(args, rows, t0)


def real_table() -> list:
    """The rule run once on every robot of ``robots.csv`` (its nominal URDF): the largest
    scatter and shift scores of its units at the judge's fit, what the solve names, and the
    contact RMS after; printed as the Markdown table of docs/howto/trust.md."""
    import csv

    from symcal.measurements.importers.mukca import campaign_from_mukca

    print("| robot | largest scatter z | largest shift z | named | contact RMS after |")
    print("|---|---|---|---|---|")
    out = []
    with open(SHARED / "robots.csv", newline="") as f:
        robots = list(csv.DictReader(f))
    for rb in robots:
        model, _ = select_identified(model_from_urdf(SHARED / rb["nominal_urdf"], "ball_link")[0])
        c, _ = campaign_from_mukca(SHARED / "data" / rb["robot"], 50.0)
        ident = Identification(model, c)
        judge, first = ident.group_judge(ident.solve(xyz=c.xyz))

        def refit(groups):
            again = judge.refit_without(groups)
            return again if again.success else None

        units = [u for u in unit_scores(judge.model, first, c, refit)["units"]
                 if np.isfinite(u["z_scatter"])]
        r = Identification(model, c).solve()
        named = [f"{e['name']} (z {e['z']:.1f}, {e['test']})"
                 for e in r.residuals.get("rejected_groups") or []]
        tv = max(units, key=lambda u: u["z_scatter"], default=None)
        ts = max(units, key=lambda u: u["z_shift"], default=None)
        row = {"robot": rb["robot"], "named": named, "rms_mm": r.residuals["contact_rms_mm"],
               "scatter": tv and (tv["name"], tv["z_scatter"]),
               "shift": ts and (ts["name"], ts["z_shift"])}
        out.append(row)
        cells = (f"{tv['z_scatter']:.1f} ({tv['name']}) | {ts['z_shift']:.1f} ({ts['name']})"
                 if units else "(fewer than 4 sockets: not tested) |")
        print(f"| {rb['robot']} | {cells} | {', '.join(named) or 'none'} | "
              f"{row['rms_mm']:.4f} mm |", flush=True)
    return out


def print_rates(out, zv, zs) -> dict:
    """The rates of a written JSON at thresholds (zv, zs), with binomial SEs."""
    for row in out["rows"]:
        kinds = [k for k in row if k != "sigma_mm"]
        print(f"sigma {row['sigma_mm']:.3g} mm, model error {out['model_error_mm']:.3g} mm, "
              f"Z_GROUP {zv:g}, Z_SHIFT {zs:g}: " + "; ".join(
                  f"{k} {'false alarm' if k == 'clean' else 'found'} "
                  "{rate:.1%} ± {se:.1%} of {draws}".format(
                      **rate([found(d, zv, zs) for d in row[k]["draws_detail"]]))
                  for k in kinds))
    return out


def write(args, rows, t0) -> dict:
    out = {"z_group": Z_GROUP, "z_shift": Z_SHIFT, "shift_mm": args.shift,
           "model_error_mm": args.model_error, "coupled": args.coupled, "positions": args.positions,
           "rows_per_socket": args.rows, "seed": args.seed, "rows": rows,
           "time_s": time.time() - t0}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    name = args.name or f"group_outliers{'' if args.seed == 0 else f'_seed{args.seed}'}.json"
    (Path(args.out) / name).write_text(json.dumps(out) + "\n")
    return out


if __name__ == "__main__":
    main()
