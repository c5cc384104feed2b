import copy

import numpy as np
import pytest

from symcal.fit.identify import Identification, SolveOptions, identify
from symcal.sim.simulate import SimulationSettings, add_noise, simulate_campaign


def test_noise_free_recovery(clean_campaign, clean_identification):
    campaign, truth = clean_campaign
    r = clean_identification.solve()
    assert r.success
    dev = r.deviations()
    assert len(dev) == 22
    err = max(abs(dev[k] - truth.deviations[k]) for k in dev)
    assert err <= 1e-6
    for g, c in truth.spheres.items():
        np.testing.assert_allclose(r.spheres[g], c, atol=1e-6, rtol=0)
    assert r.analysis["rank"] == 22


def test_paper_setting_within_4_std(noisy_campaign, noisy_result):
    truth = noisy_campaign[1]
    r = noisy_result
    assert r.success and r.analysis["rank"] == 22
    for name, p in r.parameters.items():
        assert p["std"] is not None and p["std"] > 0
        assert abs(p["deviation"] - truth.deviations[name]) <= 4 * p["std"], name
    assert 0.8 < r.analysis["sigma_posterior"] < 1.2
    assert abs(r.residuals["point_rms_mm"] - 0.02) < 0.004


def test_reported_std_matches_monte_carlo(model, clean_campaign, clean_identification):
    """Reported std within 25% of the spread of 120 noise draws on the same poses."""
    campaign = clean_campaign[0]
    rng = np.random.default_rng(7)
    devs, stds = [], []
    for _ in range(120):
        r = clean_identification.solve(xyz=add_noise(campaign, 0.02, 0.05, rng))
        assert r.success
        devs.append(list(r.deviations().values()))
        stds.append([r.parameters[n]["std"] for n in r.parameters])
    ratio = np.median(stds, axis=0) / np.std(devs, axis=0, ddof=1)
    assert np.all(np.abs(ratio - 1) < 0.25), dict(zip(model.identified, ratio.round(3)))


def test_solve_does_not_change_inputs(model, noisy_campaign):
    campaign = noisy_campaign[0]
    before_xyz, before_model = campaign.xyz.copy(), copy.deepcopy(model.nominal)
    ident = Identification(model, campaign)
    ident.solve()
    np.testing.assert_array_equal(campaign.xyz, before_xyz)
    np.testing.assert_array_equal(model.nominal, before_model)


def test_outliers_rejected_and_reported_by_line(model, clean_campaign, clean_identification):
    campaign = clean_campaign[0]
    rng = np.random.default_rng(3)
    xyz = add_noise(campaign, 0.02, 0.05, rng)
    bad_rows = [5, 77, 150]
    xyz[bad_rows, 0] += 0.5  # 25 sigma
    # Move one distance row's measurement by 0.6 mm along the gauge line
    # (about 21 sigma of a distance residual).
    pair = campaign.distance_pairs[2]
    chain = clean_identification.chain
    T = chain.tool_pose(campaign.q[pair])
    P = np.einsum("nij,nj->ni", T[:, :3, :3], campaign.xyz[pair]) + T[:, :3, 3]
    u = T[0, :3, :3].T @ (P[1] - P[0])
    xyz[pair[0]] -= 0.6 * u / np.linalg.norm(u)
    r = clean_identification.solve(xyz=xyz)
    assert r.success
    expected = sorted([int(campaign.line[i]) for i in bad_rows + list(pair)])
    assert r.residuals["rejected_lines"] == expected
    assert r.residuals["rows_rejected"] == 5
    truth = clean_campaign[1].deviations
    for name, p in r.parameters.items():
        assert abs(p["deviation"] - truth[name]) <= 4.5 * p["std"], name
    r_keep = clean_identification.solve(SolveOptions(reject_outliers=False), xyz=xyz)
    assert r_keep.residuals["rows_rejected"] == 0


def test_not_converged_is_reported(clean_identification):
    r = clean_identification.solve(SolveOptions(ipopt={"max_iter": 1}))
    assert r.success is False
    assert r.status == "Maximum_Iterations_Exceeded"
    assert any("not a calibration" in w for w in r.warnings)


def test_exact_hessian_agrees_with_gauss_newton(noisy_campaign, model, noisy_result):
    r = Identification(model, noisy_campaign[0]).solve(SolveOptions(hessian="exact"))
    assert r.success
    for name in r.parameters:
        assert abs(r.parameters[name]["deviation"] - noisy_result.parameters[name]["deviation"]) \
            <= 1e-3 * noisy_result.parameters[name]["std"]


@pytest.fixture(scope="module")
def point_only(model):
    return simulate_campaign(model, None, SimulationSettings(n_pairs=0, seed=5))


def test_point_only_bounded_flags_bound_and_warns(model, point_only):
    r = identify(model, point_only[0])
    assert r.success
    lo, hi = model.bounds()
    at = [n for n, p in r.parameters.items() if p["at_bound"]]
    assert at, "the unidentifiable scale must end on a bound"
    for k, (name, p) in enumerate(r.parameters.items()):
        assert lo[k] - 1e-9 <= p["deviation"] <= hi[k] + 1e-9
    assert any("not identifiable" in w and "distance" in w for w in r.warnings)


def test_point_only_unbounded_lengths_drift(model, point_only):
    r = identify(model, point_only[0], SolveOptions(bounded=False))
    truth = point_only[1].deviations
    # The scale direction is free: a2 and d4 drift far beyond any real error
    # (the paper's Fig. 8 collapse goes towards zero length).
    for name in ("a2", "d4"):
        assert abs(r.parameters[name]["deviation"] - truth[name]) > 5.0, name
    assert any("Fig. 8" in w for w in r.warnings)


def test_point_only_rank_and_null_direction(model, point_only):
    ident = Identification(model, point_only[0])
    r = ident.solve(SolveOptions(bounded=False, ipopt={"max_iter": 0}))
    assert r.analysis["rank"] == 21
    direction = r.analysis["unidentifiable"][0]["direction"]
    assert set(list(direction)[:2]) == {"a2", "d4"}
