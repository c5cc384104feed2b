"""Prior scales and contact sigma by the evidence (empirical Bayes): a stationary point that
is a maximum of the Laplace evidence, and recovery of known scales."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from symcal.fit import evidence
from symcal.measurements.centres import initial_sphere_centres
from symcal.fit.identify import Identification, SolveOptions
from symcal.robots.urdf import model_from_urdf
from symcal.analysis.selection import select_identified, synthetic_contact_campaign

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
needs_data = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")
SCALE_LENGTH, SCALE_ANGLE, SIGMA = 0.3, 0.08, 0.1


@pytest.fixture(scope="module")
def problem():
    """A Panda whose deviations are drawn from known scales, seen through noisy contacts."""
    from symcal.kinematics.chain import Chain

    model, _ = select_identified(model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")[0])
    rng = np.random.default_rng(7)
    devs = {n: rng.normal(0, SCALE_ANGLE if model.is_angle(n) else SCALE_LENGTH)
            for n in model.identified}
    true = model.with_deviations(devs)
    c = synthetic_contact_campaign(true, n_positions=4, rows=30, seed=7)
    contact = c.kind == "contact"
    T = Chain(true).tool_pose(c.q[contact])
    xyz = c.xyz.copy()
    xyz[contact] = np.einsum("nji,nj->ni", T[:, :3, :3], rng.normal(0, SIGMA, (contact.sum(), 3)))
    c = c.with_xyz(xyz)
    ident = Identification(model, c)
    r = ident.solve(SolveOptions(reject_outliers=False))
    return model, c, devs, ident, r


def _log_evidence(model, c, ident, length, angle, sigma):
    """Laplace log evidence of a MAP solve at fixed prior sds and contact sigma."""
    m = replace(model, prior={n: angle if model.is_angle(n) else length for n in model.prior})
    fixed = Identification(m, c)
    opts = SolveOptions(prior="fixed", estimate_sigma_contact=False, sigma_contact=sigma,
                        reject_outliers=False)
    r = fixed.solve(opts)
    assert r.success
    x = np.asarray(r.x)
    data = fixed._data(c.xyz, np.ones(c.n_rows, bool), opts, initial_sphere_centres(fixed.chain, c))
    res, J = fixed.evaluate(x, data)
    rss = float(sum(np.sum(v ** 2) for v in res.values()))
    groups = evidence.prior_groups(m, fixed.names)
    rows = fixed.layout.row0["contact"] + np.arange(3 * int((c.kind == "contact").sum()))
    step = evidence.evidence_step(J, x, rss, data["prior"], groups, fixed.x_to_file,
                                  (length, angle), (rows, res["contact"].ravel() * sigma, sigma))
    return step.log_evidence


@needs_data
def test_the_fixed_point_is_a_maximum_of_the_evidence(problem):
    """Each scale and the contact sigma moved by 30% either way lowers the log evidence."""
    model, c, _, ident, r = problem
    prior = r.solver["prior"]
    assert prior["method"] == "evidence" and prior["converged"]
    L, A = prior["scale"]["length_mm"], prior["scale"]["angle_deg"]
    s = r.solver["sigma_contact_mm"]
    best = _log_evidence(model, c, ident, L, A, s)
    assert best == pytest.approx(prior["log_evidence"], rel=1e-6, abs=1e-3)
    for k in (0.7, 1.3):
        for trial in ((L * k, A, s), (L, A * k, s), (L, A, s * k)):
            assert _log_evidence(model, c, ident, *trial) < best, trial


@needs_data
def test_the_evidence_recovers_the_scales_and_the_sigma(problem):
    """The chosen scales are those of the drawn deviations, the sigma that of the noise."""
    model, _, devs, _, r = problem
    prior = r.solver["prior"]
    rms = {g: np.sqrt(np.mean([v ** 2 for n, v in devs.items() if n in model.prior
                               and bool(model.is_angle(n)) == (g == "angle")]))
           for g in ("length", "angle")}
    assert 0.6 < prior["scale"]["length_mm"] / rms["length"] < 1.6, (prior, rms)
    assert 0.6 < prior["scale"]["angle_deg"] / rms["angle"] < 1.6, (prior, rms)
    assert abs(r.solver["sigma_contact_mm"] / SIGMA - 1) < 0.1
    assert r.verdict == "calibrated"
    # the std come from the data alone (no prior), so the errors are of their size or less
    z = [(r.parameters[n]["deviation"] - devs[n]) / r.parameters[n]["std"] for n in model.identified]
    assert np.sqrt(np.mean(np.square(z))) < 1.6


@needs_data
def test_fixed_prior_keeps_the_declared_sds(problem):
    model, c, _, ident, _ = problem
    r = ident.solve(SolveOptions(prior="fixed", reject_outliers=False))
    assert r.solver["prior"]["method"] == "fixed"
    assert r.solver["prior"]["sd"] == {n: model.prior[n] for n in model.identified if n in model.prior}


def test_a_bad_prior_option_is_an_input_error():
    from symcal.errors import InputError

    with pytest.raises(InputError, match="prior must be"):
        SolveOptions(prior="wide").check()


def test_linear_fixed_point_maximises_the_exact_evidence_of_a_linear_model():
    """On residuals linear in the parameters the Laplace evidence is exact: the fixed point
    of :func:`evidence.linear_fixed_point` is the maximum of ``log N(y; 0, J D J^T + s^2 I)``,
    found here by a general-purpose optimiser over the two scales and the sigma."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(3)
    m, n1, n2 = 120, 6, 4
    J = rng.normal(size=(m, n1 + n2))
    true = np.concatenate([rng.normal(0, 0.5, n1), rng.normal(0, 0.05, n2)])
    y = J @ true + rng.normal(0, 0.2, m)
    groups = evidence.PriorGroups(("length", "angle"), (np.arange(n1), n1 + np.arange(n2)),
                                  (1.0, 1.0))
    sigma0 = 1.0  # residuals r = (J x - y) / sigma0 at x = 0
    scales, sigma = evidence.linear_fixed_point(J / sigma0, -y / sigma0, np.zeros(n1 + n2),
                                                groups, np.ones(n1 + n2), (1.0, 1.0),
                                                (np.arange(m), sigma0))

    def neg_log_ml(v):
        s1, s2, s = np.exp(v)
        C = (J * np.r_[np.full(n1, s1 ** 2), np.full(n2, s2 ** 2)]) @ J.T + s ** 2 * np.eye(m)
        _, logdet = np.linalg.slogdet(C)
        return 0.5 * (logdet + y @ np.linalg.solve(C, y))

    best = np.exp(minimize(neg_log_ml, np.log([1.0, 1.0, 1.0]), method="Nelder-Mead",
                           options={"xatol": 1e-7, "fatol": 1e-10, "maxiter": 4000}).x)
    np.testing.assert_allclose([*scales, sigma], best, rtol=5e-3)
    # and the answer does not depend on where the iteration starts
    again, sigma2 = evidence.linear_fixed_point(J, -y, np.zeros(n1 + n2), groups,
                                                np.ones(n1 + n2), (0.01, 3.0),
                                                (np.arange(m), 1.0))
    np.testing.assert_allclose([*again, sigma2], [*scales, sigma], rtol=5e-3)


@needs_data
def test_student_t_em_at_infinite_dof_is_the_evidence_fixed_point(problem, monkeypatch):
    """``studies/prior_rules.py``'s Student-t rule is EM on a scale mixture; with infinite
    degrees of freedom its prior is Gaussian, and EM's fixed point (``s^2 = sum(u^2 + S_ii)
    / n``) must be MacKay's (``s^2 = sum u^2 / gamma``): two derivations of one maximum of the
    evidence, reached by different iterations."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "studies"))
    import prior_rules

    model, c, _, _, r = problem
    with prior_rules.rule_loop("student:1e12"):
        t = Identification(model, c).solve(SolveOptions(reject_outliers=False))
    assert t.success and r.success
    for n in model.identified:
        assert abs(t.deviations()[n] - r.deviations()[n]) <= 0.02 * r.std()[n], n
    assert t.solver["sigma_contact_mm"] == pytest.approx(r.solver["sigma_contact_mm"], rel=2e-3)
    # The loop is restored afterwards.
    from symcal.fit import identify
    from symcal.fit.prior import evidence_loop
    assert identify.evidence_loop is evidence_loop
