r"""How far can the shift test go? Other nulls and statistics for the group rule's shift score.

``studies/group_outliers.py`` calibrates the rule as ``symcal solve`` applies it. This study
asks whether another null, or another statistic, would find more of the 0.3 mm plate slips
at the same false-alarm rate. It draws the same campaigns (:func:`group_outliers.draw`: a
Panda with model error from an independent engine, a nearest-neighbour recording order),
solves and judges each one as ``symcal solve`` does, and keeps every socket's residuals at
the judge's fit with their joint angles. It then scores the shift of every socket and plate
position in five ways:

- ``rule``: symcal's score (:func:`symcal.fit.groups._shift_scores`: the mean-shift
  statistic against AR(1) rows at the sockets' pooled lag-1 correlation);
- ``rho_bias``: the same, with the pooled lag-1 correlation corrected for its small-sample
  bias (``E r = rho - (1 + 4 rho) / n``, Kendall's approximation);
- ``inflation``: the same, with every statistic divided by the campaign's median ratio of a
  socket's statistic to its null median, when above 1 ("genomic control");
- ``gp_null``: the same statistic against a null drawn, for each socket, from a Gaussian
  process over its own joint angles: a nugget (the seating noise) plus a squared-exponential
  kernel of the joint-space distance [rad] (the model error, a smooth function of the
  configuration), the three fitted to the binned semivariogram of all sockets' residuals;
  a step where the arm jumped between configurations is expected, one where it did not is
  not;
- ``gls``: the generalised-least-squares step statistic under that process's covariance
  (the residuals and the step whitened by it), against the independent-rows null.

For each, it prints the false-alarm rate (any unit named in a clean campaign) and the
share of slips found (the slipped position or one of its sockets named), at thresholds of
the shift score (the scatter test at ``Z_GROUP``, as the rule has it), and the share found
at the threshold that gives 1% false alarms in that very set of clean campaigns (an oracle
threshold, which no rule can choose: the ceiling of the score's ranking).

The figures in docs/howto/trust.md came from::

    python studies/group_nulls.py --draws 400 --moved-draws 150 --sigma 0.05 --seed 11
    python studies/group_nulls.py --draws 400 --moved-draws 150 --sigma 0.1 --seed 12

    python studies/group_nulls.py [--draws 400] [--moved-draws 150] [--sigma 0.05]
        [--model-error 0.15] [--seed 11] [--out paper_figures]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import group_outliers as S
from symcal.analysis.selection import select_identified
from symcal.fit import groups as G
from symcal.fit.identify import Identification
from symcal.robots.urdf import model_from_urdf

VARIANTS = ("rule", "rho_bias", "inflation", "gp_null", "gls")
THRESHOLDS = (3.5, 4.0, 4.5, 5.0, 5.5)
#: Length scales [rad] tried for the kernel, and the quantile bins of the semivariogram.
LENGTHS = np.exp(np.linspace(np.log(0.05), np.log(5.0), 25))
BINS = 12


def judged(model, c, wrong):
    """The draw as ``symcal solve`` judges it: the rule's record (group_outliers.record), and
    each socket's residuals [mm] and joint angles [rad] at the judge's fit."""
    ident = Identification(model, c)
    r = ident.solve(xyz=c.xyz)
    if not r.success:
        return None
    judge, first = ident.group_judge(r)

    def refit(groups):
        again = judge.refit_without(groups)
        return again if again.success else None

    us = G.unit_scores(judge.model, first, c, refit)
    dropped = list(first.residuals.get("rejected_lines", []) or [])
    sockets = {}
    for g, v in us["scatter"].items():
        rows = np.flatnonzero((c.group == g) & ~np.isin(c.line, dropped))
        sockets[g] = (v[4], np.radians(c.q[rows]))
    return {"rec": S.record(us["units"], wrong), "sockets": sockets,
            "positions": {p: m for p, m in G._positions(c).items() if len(m) > 1},
            "z_scatter": {u["name"]: u["z_scatter"] for u in us["units"]}}


def semivariogram_fit(sockets):
    """``(length [rad], nugget, sill)`` of ``gamma(d) = nugget + sill (1 - exp(-d^2 / 2
    length^2))`` fitted (non-negative least squares at each length, the best length) to the
    medians of ``|e_i - e_j|^2 / 2 dim`` over pairs of rows of one socket, in quantile bins of
    their joint-space distance (over the median of a chi-square's mean, so that it estimates
    the variance: a median, so that a socket that slipped does not lead)."""
    from scipy.optimize import nnls
    from scipy.stats import chi2

    d, g = [], []
    for e, q in sockets.values():
        i, j = np.triu_indices(len(e), 1)
        d.append(np.linalg.norm(q[i] - q[j], axis=1))
        g.append(np.sum((e[i] - e[j]) ** 2, 1) / (2 * e.shape[1]))
    d, g = np.concatenate(d), np.concatenate(g)
    dim = next(iter(sockets.values()))[0].shape[1]
    b = np.clip(np.searchsorted(np.quantile(d, np.linspace(0, 1, BINS + 1)), d, "right") - 1,
                0, BINS - 1)
    dm = np.array([np.median(d[b == k]) for k in range(BINS)])
    gm = np.array([np.median(g[b == k]) for k in range(BINS)]) / (chi2.median(dim) / dim)
    best = min(((nnls(np.stack([np.ones(BINS), 1 - np.exp(-dm ** 2 / (2 * ell ** 2))], 1),
                      gm), ell) for ell in LENGTHS), key=lambda t: t[0][1])
    return best[1], best[0][0][0], best[0][0][1]


def kernel(q, fit):
    ell, nugget, sill = fit
    d2 = np.sum((q[:, None] - q[None]) ** 2, 2)
    K = sill * np.exp(-d2 / (2 * ell ** 2)) + (nugget + 1e-6 * (nugget + sill)) * np.eye(len(q))
    return K / np.mean(np.diag(K))


def gp_null(q, dim, fit, draws=G.NULL_DRAWS, seed=0):
    """Sorted shift statistics of `draws` residual sets drawn from the fitted process at the
    socket's joint angles `q`."""
    L = np.linalg.cholesky(kernel(q, fit))
    w = np.random.default_rng(seed).standard_normal((draws, len(q), dim))
    return np.sort(G._shift_max(np.einsum("ij,mjd->mid", L, w)))


def gls_statistic(e, q, fit, min_segment=G.MIN_SEGMENT):
    """The largest step statistic over the splits, with the residuals, the constant and the
    step whitened by the fitted process's covariance at `q` (its Cholesky factor)."""
    from scipy.linalg import solve_triangular

    n, dim = e.shape
    L = np.linalg.cholesky(kernel(q, fit))
    k = np.arange(min_segment, n - min_segment + 1)
    ew, one, S_ = (solve_triangular(L, x, lower=True) for x in
                   (e, np.ones(n), (np.arange(n)[:, None] >= k[None]).astype(float)))
    u = one / np.linalg.norm(one)
    ew, S_ = ew - np.outer(u, u @ ew), S_ - np.outer(u, u @ S_)
    between = np.sum((S_.T @ ew) ** 2 / np.sum(S_ ** 2, 0)[:, None], 1)
    within = (np.sum(ew ** 2) - between) / (dim * (n - 2))
    return float(np.max(between / within))


def _sum_null(nulls):
    if len(nulls) == 1:
        return nulls[0]
    rng = np.random.default_rng(len(nulls))
    m = min(len(v) for v in nulls)
    return np.sort(sum(rng.permutation(v)[:m] for v in nulls))


def variant_scores(d) -> dict:
    """``{variant: {unit: shift score}}`` of one judged draw."""
    E = {g: v[0] for g, v in d["sockets"].items()}
    units = {**{g: [g] for g in E}, **d["positions"]}
    n = np.median([len(e) for e in E.values()])
    r = float(np.median([G.lag1_correlation(e) for e in E.values()]))
    stat = {g: G.shift_statistic(e) for g, e in E.items()}
    fit = semivariogram_fit(d["sockets"])
    out = {}
    for v in VARIANTS:
        rho = float(np.clip((r + 1 / n) / (1 - 4 / n) if v == "rho_bias" else r, 0, 0.9))
        t = stat
        if v == "gls":
            t = {g: gls_statistic(e, q, fit) for g, (e, q) in d["sockets"].items()}
        if v == "gp_null":
            nulls = {g: gp_null(q, e.shape[1], fit, seed=i)
                     for i, (g, (e, q)) in enumerate(d["sockets"].items())}
        else:
            nulls = {g: G._null_shift(len(e), e.shape[1], 0.0 if v == "gls" else rho)
                     for g, e in E.items()}
        c = 1.0
        if v == "inflation":
            c = max(1.0, float(np.median([t[g] / np.median(nulls[g]) for g in E])))
        out[v] = {u: G._normal_score(sum(t[g] for g in m) / c, _sum_null([nulls[g] for g in m]))
                  for u, m in units.items()}
    return out


def summary(draws) -> dict:
    """Per variant: false alarms and slips found at each threshold, and found at the clean
    campaigns' own 99th percentile (the oracle threshold)."""
    out = {}
    for v in VARIANTS:
        cl = np.array([(x["zv"], x["zs"][v]) for x in draws if x["wrong"] is None])
        mv = np.array([(x["zv"], x["zs"][v]) for x in draws if x["wrong"] is not None])
        if not len(cl) or not len(mv):
            continue
        row = {"clean": len(cl), "moved": len(mv), "thresholds": {}}
        for t in THRESHOLDS:
            fa = float(np.mean((cl[:, 0] > G.Z_GROUP) | (cl[:, 1] > t)))
            det = float(np.mean((mv[:, 0] > G.Z_GROUP) | (mv[:, 1] > t)))
            row["thresholds"][str(t)] = {"false_alarm": fa, "found": det}
        row["found_at_oracle_1pct"] = float(np.mean(mv[:, 1] > np.quantile(cl[:, 1], 0.99)))
        out[v] = row
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=400, help="clean campaigns")
    ap.add_argument("--moved-draws", type=int, default=150, help="moved campaigns")
    ap.add_argument("--sigma", type=float, default=0.05, help="seating noise per coordinate [mm]")
    ap.add_argument("--model-error", type=float, default=0.15, help="see group_outliers.py [mm]")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--out", default="paper_figures")
    args = ap.parse_args(argv)
    model, _ = select_identified(model_from_urdf(S.SHARED / "urdf" / "panda.urdf",
                                                 "ball_link")[0])
    rng = np.random.default_rng(args.seed)
    t0, draws = time.time(), []
    for kind, n in (("clean", args.draws), ("moved", args.moved_draws)):
        for _ in range(n):
            c, wrong = S.draw(model, rng, args.sigma, 6, 30, args.model_error, kind, 0.3)
            d = judged(model, c, wrong)
            if d is None:
                continue
            zs = variant_scores(d)
            mine = (lambda u: True) if wrong is None else \
                (lambda u: u == wrong or u.startswith(wrong + "/"))
            zv = max(z for u, z in d["z_scatter"].items() if mine(u))
            draws.append({"wrong": wrong, "rule_record": d["rec"], "zv": zv,
                          "zs": {v: max(z for u, z in s.items() if mine(u))
                                 for v, s in zs.items()}})
    out = {"sigma_mm": args.sigma, "model_error_mm": args.model_error, "seed": args.seed,
           "z_group": G.Z_GROUP, "z_shift": G.Z_SHIFT, "summary": summary(draws),
           "draws": draws, "time_s": time.time() - t0}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / f"group_nulls_seed{args.seed}.json").write_text(json.dumps(out) + "\n")
    for v, row in out["summary"].items():
        print(f"sigma {args.sigma:g} mm, {v}: " + "; ".join(
            f"z>{t}: false alarm {x['false_alarm']:.1%}, found {x['found']:.1%}"
            for t, x in row["thresholds"].items())
            + f"; found at the oracle 1% threshold {row['found_at_oracle_1pct']:.1%} "
            f"({row['clean']} clean, {row['moved']} moved)")
    return out


if __name__ == "__main__":
    main()
