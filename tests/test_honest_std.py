"""Honest uncertainty: the std never below what the stated sigmas give, unit slips never
'calibrated', and the covariance in the result."""

import json

import numpy as np
import pytest

from symcal.fit.identify import identify
from symcal.fit.result import result_from_json


def test_metres_campaign_is_not_calibrated_and_its_std_are_not_smaller(model, noisy_campaign,
                                                                       noisy_result):
    """Camera coordinates in metres: 'poor fit' naming metres, and no std at all (a std of a
    campaign read in the wrong units would mislead), never the old 1000x smaller ones."""
    c = noisy_campaign[0]
    metres = c.with_xyz(c.xyz / 1000.0)
    r = identify(model, metres)
    assert r.verdict == "poor fit" and "metres?" in r.verdict_reason
    assert r.analysis["sigma_posterior"] < 0.01 and r.analysis["std_scale"] == 1.0
    assert all(r.parameters[n]["std"] is None for n in model.identified)
    assert r.covariance == {} and any("not reported" in w for w in r.warnings)
    assert all(noisy_result.parameters[n]["std"] > 0 for n in model.identified)


def test_swapped_columns_get_their_own_hint(model, noisy_campaign):
    c = noisy_campaign[0]
    swapped = c.with_xyz(c.xyz[:, [2, 1, 0]])
    r = identify(model, swapped)
    assert r.verdict != "calibrated" and "swapped?" in r.verdict_reason


def test_std_scale_is_max_of_one_and_sigma_0(noisy_result):
    s0 = noisy_result.analysis["sigma_posterior"]
    assert noisy_result.analysis["std_scale"] == pytest.approx(max(1.0, s0))


def test_too_large_a_sigma_is_named(model, noisy_campaign):
    from symcal.fit.identify import Identification, SolveOptions

    r = Identification(model, noisy_campaign[0]).solve(SolveOptions(sigma_point=0.2))
    assert r.analysis["sigma_posterior"] < 0.3
    assert "smaller than the stated sigma" in r.verdict_reason


def test_covariance_in_the_result_reproduces_the_std(tmp_path, noisy_result):
    """The named covariance's diagonal is the std to 1e-12, and it survives the JSON."""
    path = tmp_path / "r.json"
    noisy_result.to_json(path)
    back = result_from_json(path)
    cov = back.covariance
    assert cov["names"] == [n for n, p in noisy_result.parameters.items() if not p["at_bound"]]
    m = np.array(cov["matrix"], dtype=float)
    assert m.shape == (len(cov["names"]),) * 2 and np.allclose(m, m.T, rtol=0, atol=1e-18)
    for k, n in enumerate(cov["names"]):
        assert np.sqrt(m[k, k]) == pytest.approx(noisy_result.parameters[n]["std"], rel=1e-12)
    assert json.loads(path.read_text())["covariance"]["names"] == cov["names"]


def test_solve_and_analyze_give_the_same_std_on_real_contact_data():
    """panda_3 (MUKCa): analyze --result reproduces the solve's std to 1e-9 (its sigmas,
    its rejected rows, its max(1, sigma_0))."""
    from pathlib import Path

    from symcal.analysis.identifiability import analyze_campaign
    from symcal.fit.identify import Identification
    from symcal.measurements.importers.mukca import campaign_from_mukca
    from symcal.robots.urdf import model_from_urdf
    from symcal.analysis.selection import select_identified

    mukca = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
    if not mukca.is_dir():
        pytest.skip("../shared/data/mukca not present")
    model, _ = select_identified(model_from_urdf(mukca / "urdf" / "panda.urdf", "ball_link")[0])
    campaign, _ = campaign_from_mukca(mukca / "data" / "panda_3", 50.0)
    r = Identification(model, campaign).solve()
    a = analyze_campaign(model, campaign, r)
    for n in model.identified:
        assert a["std"][n] == pytest.approx(r.parameters[n]["std"], rel=1e-9), n
    assert a["settings"]["sigma_contact_mm"] == r.solver["sigma_contact_mm"]


def test_errormap_uncertainty_matches_monte_carlo(model, clean_campaign, clean_identification):
    """The predicted tool-position std from the result's covariance against the spread of
    the calibrated tool position over 200 noisy solves: within 15% at every configuration."""
    from symcal.kinematics.chain import Chain
    from symcal.use.errormap import error_map, tool_position_std_from_covariance
    from symcal.sim.simulate import add_noise

    campaign = clean_campaign[0]
    rng = np.random.default_rng(11)
    q = rng.uniform(model.limits[:, 0], model.limits[:, 1], (20, model.n_joints))
    chain = Chain(model)
    ref = clean_identification.solve()
    cal = model.with_deviations(ref.deviations())
    predicted = tool_position_std_from_covariance(model, cal, ref.covariance, q)
    P = []
    for _ in range(200):
        r = clean_identification.solve(xyz=add_noise(campaign, 0.02, 0.0, rng))
        assert r.success
        P.append(chain.tool_pose(q, model.with_deviations(r.deviations()).nominal_vector())[:, :3, 3])
    P = np.array(P)  # (draws, poses, 3)
    spread = np.sqrt(np.sum(np.var(P, axis=0, ddof=1), axis=1))
    ratio = predicted / spread
    assert np.all(np.abs(ratio - 1) < 0.15), ratio.round(3)
    m = error_map(model, cal, n_poses=500, n_grid=5, covariance=ref.covariance)
    assert 0 < m["summary"]["std_mean_mm"] <= m["summary"]["std_max_mm"]
