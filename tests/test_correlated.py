"""Contact errors correlated within a socket (``--errors correlated``): the evidence finds the
sizes of errors drawn from the model, the std then match the errors, independent errors leave
the fit as it was, and the answer is the generalised least-squares optimum (a dense check)."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import block_diag

from symcal.analysis.selection import select_identified, synthetic_contact_campaign
from symcal.cli.main import main
from symcal.errors import InputError
from symcal.fit import correlated, evidence
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.chain import Chain
from symcal.kinematics.model_toml import model_from_toml
from symcal.measurements.campaign_csv import campaign_to_csv
from symcal.measurements.centres import initial_sphere_centres
from symcal.measurements.importers.mukca import campaign_from_mukca
from symcal.robots.urdf import model_from_urdf
from symcal.use.evaluate import evaluate_contacts, split_campaign

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
pytestmark = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")
SIGMA, AMPLITUDE, LENGTH = 0.05, 0.15, 0.5  # mm, mm, rad


@pytest.fixture(scope="module")
def model():
    return select_identified(model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")[0])[0]


def campaign(model, seed, amplitude):
    """A Panda with known deviations seen through contacts whose errors are white (SIGMA) plus,
    per socket and coordinate, a draw of the model's process (its socket mean removed)."""
    rng = np.random.default_rng(seed)
    devs = {n: rng.normal(0, 0.08 if model.is_angle(n) else 0.3) for n in model.identified}
    true = model.with_deviations(devs)
    c = synthetic_contact_campaign(true, n_positions=4, rows=30, seed=seed)
    contact = np.flatnonzero(c.kind == "contact")
    T = Chain(true).tool_pose(c.q[contact])
    err = rng.normal(0, SIGMA, (len(contact), 3))
    q = np.radians(c.q[contact])
    for g in np.unique(c.group[contact]):
        sel = np.flatnonzero(c.group[contact] == g)
        d2 = np.sum((q[sel][:, None] - q[sel][None]) ** 2, axis=-1)
        K = amplitude ** 2 * np.exp(-0.5 * d2 / LENGTH ** 2) + 1e-12 * np.eye(len(sel))
        draw = np.linalg.cholesky(K) @ rng.normal(size=(len(sel), 3))
        err[sel] += draw - draw.mean(axis=0)
    xyz = c.xyz.copy()
    xyz[contact] = np.einsum("nji,nj->ni", T[:, :3, :3], err)
    return c.with_xyz(xyz), devs


def _z(model, result, devs):
    d, s = result.deviations(), result.std()
    return np.array([(d[n] - devs[n]) / s[n] for n in model.identified])


def test_evidence_finds_the_sizes_and_the_std_match_the_errors(model):
    z_ind, z_cor = [], []
    for seed in (1, 2, 3):
        c, devs = campaign(model, seed, AMPLITUDE)
        ind = Identification(model, c).solve(SolveOptions(reject_outliers=False))
        cor = Identification(model, c).solve(SolveOptions(errors="correlated",
                                                          reject_outliers=False))
        assert cor.success and cor.verdict == "calibrated"
        e = cor.solver["errors"]
        assert e["model"] == "correlated within a socket"
        assert e["sigma_mm"] == pytest.approx(SIGMA, rel=0.25)
        assert e["amplitude_mm"] == pytest.approx(AMPLITUDE, rel=0.25)
        assert e["length_rad"] == pytest.approx(LENGTH, rel=0.25)
        assert e["log_evidence"] > e["log_evidence_independent"] + 50
        z_ind.append(_z(model, ind, devs))
        z_cor.append(_z(model, cor, devs))
    rms_ind, rms_cor = (float(np.sqrt(np.mean(np.square(z)))) for z in (z_ind, z_cor))
    # 69 deviations: the generalised fit's std describe its errors (1.13 here, MAP shrinkage
    # included); the independent fit's are too small for the same rows (1.51).
    assert rms_cor < 1.3
    assert rms_ind > 1.25 * rms_cor


def test_independent_errors_leave_the_fit_as_it_was(model):
    c, _ = campaign(model, 4, 0.0)
    ind = Identification(model, c).solve(SolveOptions(reject_outliers=False))
    cor = Identification(model, c).solve(SolveOptions(errors="correlated", reject_outliers=False))
    e = cor.solver["errors"]
    # No structure to find: the evidence gains a few nats at most (a process shorter than the
    # rows' spacing is white noise by another name), or prefers the independent model; the
    # deviations stay put either way.
    assert (e["model"] == "independent" and "prefers independent" in e["reason"]) or \
        e["log_evidence"] - e["log_evidence_independent"] < 5.0
    for n in model.identified:
        assert abs(cor.deviations()[n] - ind.deviations()[n]) < 0.3 * ind.std()[n], n


def test_the_answer_is_the_generalised_least_squares_optimum(model):
    """At the returned estimate, the gradient of the generalised objective, assembled here with
    dense matrices (the whole covariance, block by block), vanishes."""
    c, _ = campaign(model, 5, AMPLITUDE)
    ident = Identification(model, c)
    r = ident.solve(SolveOptions(errors="correlated", reject_outliers=False))
    e = r.solver["errors"]
    hyp = (e["sigma_mm"], e["amplitude_mm"], e["length_rad"])
    opts = replace(SolveOptions(), sigma_contact=r.solver["sigma_contact_mm"])
    keep = np.ones(c.n_rows, bool)
    prior = r.solver["prior"]["scale"]  # the widths the solve used
    groups = evidence.prior_groups(model, ident.names)
    P = groups.precision([prior["length_mm"], prior["angle_deg"]], ident.x_to_file, ident.nx)
    data = ident._data(c.xyz, keep, opts, initial_sphere_centres(ident.chain, c), P)
    blocks = correlated.socket_blocks(ident.layout, keep)

    def gradient(x):
        lin = correlated._Linear(ident.problem, np.asarray(x, float), data, opts.sigma_contact)
        covs = []
        for rows, d2 in blocks:
            K = hyp[1] ** 2 * np.exp(-0.5 * d2 / hyp[2] ** 2)
            H = np.eye(len(rows)) - 1.0 / len(rows)
            covs += [H @ K @ H + hyp[0] ** 2 * np.eye(len(rows))] * 3
        order = np.concatenate([3 * rows + k for rows, _ in blocks for k in range(3)])
        C = block_diag(*covs)
        Jc, ec = lin.Jc[order], lin.e[order]
        return lin.J_o.T @ lin.r_o + Jc.T @ np.linalg.solve(C, ec) + P * lin.x

    x_ind = Identification(model, c).solve(SolveOptions(reject_outliers=False)).x
    g_ind, g_cor = np.linalg.norm(gradient(x_ind)), np.linalg.norm(gradient(r.x))
    assert g_cor < 1e-3 * g_ind


def test_errors_option_is_checked():
    with pytest.raises(InputError, match="--errors"):
        SolveOptions(errors="correlatd").check()


def test_cli_on_a_real_arm_prefers_correlated_errors_and_extrapolates_better(tmp_path, capsys):
    """panda_7, fitted on its front plate and scored on its right one: the evidence prefers the
    correlated errors, and the generalised fit carries better to the other plate (0.247 against
    0.313 mm in studies/prior_rules.py)."""
    assert main(["urdf", "import", str(MUKCA / "urdf" / "panda.urdf"), "--tip", "ball_link",
                 "--out", str(tmp_path / "m.toml")]) == 0
    campaign, _ = campaign_from_mukca(MUKCA / "data" / "panda_7", 50.0)
    train, test = split_campaign(campaign, fit_on="front")
    campaign_to_csv(train, tmp_path / "train.csv")
    scores = {}
    for errors in ("independent", "correlated"):
        out = tmp_path / f"{errors}.json"
        assert main(["solve", "--model", str(tmp_path / "m.toml"), "--data",
                     str(tmp_path / "train.csv"), "--out", str(out), "--errors", errors]) == 0
        r = json.loads(out.read_text())
        assert r["verdict"] == "calibrated"
        m = model_from_toml(tmp_path / "m.toml")
        devs = {n: p["deviation"] for n, p in r["parameters"].items()}
        scores[errors] = evaluate_contacts(m.with_deviations(devs), test)["consistency_rms_mm"]
    e = r["solver"]["errors"]
    assert e["log_evidence"] > e["log_evidence_independent"] + 10
    assert "contact errors correlated within a socket" in capsys.readouterr().out
    assert scores["correlated"] < 0.9 * scores["independent"]


def test_an_undetermined_fit_falls_back_to_independent_errors_and_says_why(model):
    """Every candidate parameter, no prior: the base rotation (theta1) and height (d1) are
    held by no row. The solve itself is 'not identifiable'; the generalised fit is not made,
    and the result says so instead of reporting sizes from a singular system."""
    from dataclasses import replace as dc_replace

    full = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")[0]
    flat = dc_replace(full, prior={})
    c, _ = campaign(model, 6, AMPLITUDE)
    r = Identification(flat, c).solve(SolveOptions(errors="correlated", reject_outliers=False))
    assert r.verdict == "not identifiable"
    e = r.solver["errors"]
    assert e["model"] == "independent" and "held by no row" in e["reason"]
