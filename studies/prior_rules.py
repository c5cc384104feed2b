"""Rules for an imported arm's prior width, each scored on issue 16's acceptance, robot by robot.

The question (issue 16): is there a rule that chooses the width of an imported
arm's Gaussian prior from the fit's own data and meets every accuracy item at
once, in both protocols? This study scores the candidate rules on the same
rows as ``benchmarks/peer_figaroh.py`` (70/30 splits, seeds 0 and 1) and on
the fit on the authors' position (``studies/mukca_holdout.py``), on the nine
robots of ``shared/``. None of the rules here has a constant chosen on these
robots; the fixed widths are multiples of the import's declared sds.

- ``evidence``: symcal's default (:mod:`symcal.fit.evidence`, one width for the
  lengths, one for the angles, MacKay's fixed point).
- ``fixed:K``: the import's declared sds (0.4 mm / 0.25 deg) times K, held
  fixed; ``fixed:1000`` is as good as no prior.
- ``ard``: the evidence with one width per parameter (automatic relevance
  determination, MacKay's fixed point per parameter).
- ``student:NU``: a Student-t prior per parameter (NU degrees of freedom), one
  scale for the lengths and one for the angles, by EM (the t as a scale
  mixture of Gaussians, the posterior's diagonal counted).
- ``gcv``: generalised cross-validation over a log grid of the two widths
  (``N rss / (N - tr H)^2`` of the whitened residuals, the hat matrix counting
  the prior).
- ``gp`` changes the error model, not the prior: ``--errors correlated``
  (:mod:`symcal.fit.correlated`), the contact errors of one socket correlated
  over the joint angles, sizes by the evidence, generalised least squares.
- ``compliance``: ``--nongeometric compliance``, a gravity-compliance term on
  every joint, its prior width by the evidence; ``compliance+gp``: both.

Every alternative replaces :func:`symcal.fit.prior.evidence_loop` for the fits
of its own rows (the solve, the outlier rejection and the scoring are
symcal's), so only the rule differs.

The flags of the table are the acceptance items: ``C`` consistency more than
1% above the best of {symcal of the issue's day, FIGAROH}, ``S`` spacing error
more than 0.01 mm above FIGAROH's (the split), ``A`` consistency above the
authors' URDF and ``P`` more than 1% above the previous default (fit on one).
FIGAROH's figures are those of ``--reference`` (the docs' run of the peer
benchmark; FIGAROH was not re-run here: 27 min alone).

Writes ``prior_rules.json`` and ``prior_rules.md`` into ``--out``.

    python studies/prior_rules.py [--rules evidence,fixed:1,...,compliance+gp]
        [--reference paper_figures/peer_figaroh_2026-12-17.json] [--out paper_figures]
"""

from __future__ import annotations

import json
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

from _common import parse
from mukca_holdout import PREVIOUS, SHARED, fit_position, load_robot
from symcal.fit import evidence, identify
from symcal.fit.identify import Identification, SolveOptions
from symcal.fit.prior import _kept_contact
from symcal.use.evaluate import evaluate_contacts, split_campaign

RULES = "evidence,fixed:1,fixed:5,fixed:1000,ard,student:1,gcv,gp,compliance,compliance+gp"
REFERENCE = Path(__file__).resolve().parents[1] / "paper_figures" / "peer_figaroh_2026-12-17.json"
#: EM / fixed-point iterations at most, and their relative tolerance.
MAX_ITER, RTOL = 200, 1e-3


def _student_loop(nu: float, per_parameter: bool):
    """An `evidence_loop` whose prior is a Student-t with `nu` dof per parameter (EM), or
    with `per_parameter` an ARD Gaussian (one width each, MacKay's fixed point)."""

    def loop(problem, solver, pack, x, options, keep, bounds, groups, stats, model_precision):
        lay, (lbx, ubx), xf = problem.layout, bounds, problem.x_to_file
        kept_c, rows_c = _kept_contact(lay, keep)
        estimate = options.estimate_sigma_contact and len(lay.contact_rows) > 0
        sigma_c = options.sigma_contact
        idx_all = np.concatenate(groups.index)
        start = np.concatenate([np.full(len(i), s) for i, s in zip(groups.index, groups.start)])
        tau = start.copy()  # each parameter's prior sd [file units]
        converged = False
        for _ in range(MAX_ITER):
            P = np.zeros(problem.nx)
            P[idx_all] = (xf[idx_all] / tau) ** 2
            options = replace(options, sigma_contact=sigma_c)
            data = pack(options, P)
            sol = solver(x0=x, p=data["P"], lbx=lbx, ubx=ubx)
            if not solver.stats()["success"]:
                break
            stats = solver.stats()
            x = np.asarray(sol["x"]).ravel()
            res, J = problem.evaluate(x, data)
            S, _ = evidence._inverse(J.T @ J + np.diag(P))
            u2 = (x[idx_all] * xf[idx_all]) ** 2
            old = np.r_[tau, sigma_c]
            if per_parameter:  # MacKay: tau^2 = u^2 / gamma, gamma = 1 - P S
                gamma = 1.0 - P[idx_all] * np.diag(S)[idx_all]
                tau = np.maximum(np.sqrt(u2 / np.maximum(gamma, 1e-9)), 1e-3 * start)
            else:  # EM for the t: weights (nu + 1) / (nu + E[u^2] / s^2), s per group
                E = u2 + np.diag(S)[idx_all] * xf[idx_all] ** 2
                o = 0
                for i, s0 in zip(groups.index, groups.start):
                    e, s = E[o:o + len(i)], s0
                    for _ in range(50):
                        w = (nu + 1.0) / (nu + e / s ** 2)
                        s = max(float(np.sqrt(np.sum(w * e) / len(i))), 1e-3 * s0)
                    tau[o:o + len(i)] = s / np.sqrt(w)
                    o += len(i)
            if estimate:
                sigma_c = evidence.variance_component(
                    J[rows_c], S, res["contact"].ravel()[kept_c] * sigma_c) or sigma_c
            if np.max(np.abs(np.r_[tau, sigma_c] / old - 1.0)) < RTOL:
                converged = True
                break
        P = np.zeros(problem.nx)
        P[idx_all] = (xf[idx_all] / tau) ** 2
        info = {"method": "ard" if per_parameter else f"student:{nu:g}", "converged": converged,
                "sd": dict(zip(map(str, idx_all.tolist()), tau.tolist())),
                "sigma_contact_mm": sigma_c if estimate else None}
        return x, replace(options, sigma_contact=sigma_c), P, info, stats, 0

    return loop


def _gcv_loop(problem, solver, pack, x, options, keep, bounds, groups, stats, model_precision):
    """An `evidence_loop` that takes the two widths with the smallest GCV score on a grid
    (1/8 to 16 times the declared sds, lengths 10 steps by angles 5)."""
    (lbx, ubx), xf = bounds, problem.x_to_file
    factors = np.exp(np.linspace(np.log(0.125), np.log(16.0), 10))
    best = None
    for fl in factors:
        for fa in factors[::2]:
            scales = [s * f for s, f in zip(groups.start, (fl, fa))] + list(groups.start[2:])
            P = groups.precision(scales, xf, problem.nx)
            data = pack(options, P)
            sol = solver(x0=x, p=data["P"], lbx=lbx, ubx=ubx)
            if not solver.stats()["success"]:
                continue
            xs = np.asarray(sol["x"]).ravel()
            res, J = problem.evaluate(xs, data)
            r = np.concatenate([np.asarray(v).ravel() for v in res.values()])
            n = int(np.any(J != 0, axis=1).sum())  # rejected rows are zero rows
            G = J.T @ J
            S, _ = evidence._inverse(G + np.diag(P))
            score = n * float(r @ r) / (n - float(np.sum(S * G))) ** 2
            if best is None or score < best[0]:
                best = (score, scales, xs, P, solver.stats())
    if best is None:
        return x, options, model_precision, {"method": "gcv", "converged": False,
                                             "sigma_contact_mm": None}, stats, 0
    _, scales, x, P, stats = best
    info = {"method": "gcv", "converged": True, "scale": dict(zip(groups.names, scales)),
            "sigma_contact_mm": None}
    return x, options, P, info, stats, 0


@contextmanager
def rule_loop(rule: str):
    """The prior rule `rule` in place of the evidence loop, for the fits inside."""
    loop = None
    if rule == "ard":
        loop = _student_loop(0.0, True)
    elif rule.startswith("student:"):
        loop = _student_loop(float(rule.split(":")[1]), False)
    elif rule == "gcv":
        loop = _gcv_loop
    saved = identify.evidence_loop
    if loop is not None:
        identify.evidence_loop = loop
    try:
        yield
    finally:
        identify.evidence_loop = saved


def fit_scores(model, rule, train, test) -> dict:
    from symcal.analysis.nongeometric import Terms, solve_nongeometric

    options = SolveOptions(errors="correlated" if rule.endswith("gp") else "independent")
    if rule.startswith("fixed:"):
        k = float(rule.split(":")[1])
        model = replace(model, prior={n: v * k for n, v in model.prior.items()})
        options = replace(options, prior="fixed")
    if rule.startswith("compliance"):
        model, r = solve_nongeometric(model, train, options, Terms(compliance=True))
    else:
        with rule_loop(rule):
            r = Identification(model, train).solve(options)
    e = evaluate_contacts(model.with_deviations(r.deviations()), test)
    return {"consistency_mm": e["consistency_rms_mm"], "spacing_mm": e["spacing_mean_mm"],
            "verdict": r.verdict}


def main(argv=None):
    args = parse(__doc__, argv, data=(str, str(SHARED / "data"), "robot folders"),
                 urdf=(str, str(SHARED / "urdf"), "nominal URDFs"),
                 calibrated=(str, str(SHARED / "calibrated_urdf"), "the authors' URDFs"),
                 rules=(str, RULES, "comma-separated rules"),
                 reference=(str, str(REFERENCE), "FIGAROH's and the issue's symcal figures"))
    t0 = time.perf_counter()
    rules = args.rules.split(",")
    ref = json.loads(Path(args.reference).read_text())["robots"]
    out = {}
    for folder in sorted(p for p in Path(args.data).iterdir() if p.is_dir()):
        loaded = load_robot(folder, Path(args.urdf), Path(args.calibrated))
        if loaded is None:
            continue
        _, model, _, authors, campaign, positions = loaded
        folds = {f"split{s}": split_campaign(campaign, 0.7, s) for s in (0, 1)}
        if len(positions) > 1:
            folds["one"] = split_campaign(campaign, fit_on=fit_position(positions))
        res = {"rules": {}}
        if "one" in folds:
            train, test = folds["one"]
            prev = Identification(model, train).solve(PREVIOUS)
            res["previous_one_mm"] = evaluate_contacts(
                model.with_deviations(prev.deviations()), test)["consistency_rms_mm"]
            res["authors_one_mm"] = (evaluate_contacts(authors, test)["consistency_rms_mm"]
                                     if authors else None)
        for rule in rules:
            res["rules"][rule] = {k: fit_scores(model, rule, *f) for k, f in folds.items()}
        out[folder.name] = res
        print(f"{folder.name}: done", flush=True)
    text = table(out, rules, ref)
    print(text)
    dest = Path(args.out)
    (dest / "prior_rules.md").write_text(text)
    (dest / "prior_rules.json").write_text(json.dumps(
        {"results": out, "rules": rules, "reference": Path(args.reference).name,
         "runtime_s": time.perf_counter() - t0}, indent=1) + "\n")
    return out


def _split(r):
    s = [r[k] for k in ("split0", "split1")]
    return (float(np.mean([v["consistency_mm"] for v in s])),
            float(np.mean([v["spacing_mm"] for v in s])))


def table(out, rules, ref) -> str:
    lines = ["Split: consistency / spacing error [mm], mean of seeds 0 and 1 (FIGAROH's rows); "
             "fit on one position: consistency [mm]. Flags: C consistency > 1% above the best "
             "of {symcal on the issue's day, FIGAROH}; S spacing > FIGAROH's + 0.01 mm; A above "
             "the authors' URDF; P > 1% above the previous default (fit on one).", "",
             "| rule | " + " | ".join(out) + " | mean spacing (FIGAROH "
             f"{np.mean([ref[r]['figaroh'][1] for r in out]):.4f}) | items failed |",
             "|---|" + "---|" * (len(out) + 2)]
    for rule in rules:
        cells, spacing, failed = [], [], 0
        for robot, res in out.items():
            r = res["rules"][rule]
            c, s = _split(r)
            fc, fs = ref[robot]["figaroh"]
            flags = ("C" if c > 1.01 * min(fc, ref[robot]["symcal"][0]) else "") + \
                    ("S" if s > fs + 0.01 else "")
            cell = f"{c:.4f} / {s:.3f}"
            if "one" in r:
                o = r["one"]["consistency_mm"]
                a, p = res["authors_one_mm"], res["previous_one_mm"]
                flags += ("A" if a is not None and o > a else "") + ("P" if o > 1.01 * p else "")
                cell += f"; {o:.4f}"
            failed += len(flags)
            spacing.append(s)
            cells.append(cell + (f" **{flags}**" if flags else ""))
        ms = float(np.mean(spacing))
        mean_ok = ms <= np.mean([ref[r]["figaroh"][1] for r in out])
        failed += 0 if mean_ok else 1
        lines.append(f"| {rule} | " + " | ".join(cells) + f" | {ms:.4f}"
                     f"{'' if mean_ok else ' **M**'} | {failed} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
