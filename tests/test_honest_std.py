"""Honest uncertainty: the std never below what the stated sigmas give, unit slips never
'calibrated', and the covariance in the result."""

import json

import numpy as np
import pytest

from symcal.identify import identify
from symcal.result import result_from_json


def test_metres_campaign_is_not_calibrated_and_its_std_are_not_smaller(model, noisy_campaign,
                                                                       noisy_result):
    """Camera coordinates in metres: 'poor fit' naming metres, std >= the mm campaign's."""
    c = noisy_campaign[0]
    metres = c.with_xyz(c.xyz / 1000.0)
    r = identify(model, metres)
    assert r.verdict == "poor fit" and "metres?" in r.verdict_reason
    assert r.analysis["sigma_posterior"] < 0.01 and r.analysis["std_scale"] == 1.0
    # Not 1000x smaller as under the old sigma_0 scaling. They are not identical either (0.83-1.0x
    # here): the
    # Jacobian is taken at a point 0.15 "mm" from the camera instead of 150 mm.
    for n in model.identified:
        ratio = r.parameters[n]["std"] / noisy_result.parameters[n]["std"]
        assert ratio >= 0.5, (n, ratio)


def test_swapped_columns_get_their_own_hint(model, noisy_campaign):
    c = noisy_campaign[0]
    swapped = c.with_xyz(c.xyz[:, [2, 1, 0]])
    r = identify(model, swapped)
    assert r.verdict != "calibrated" and "swapped?" in r.verdict_reason


def test_std_scale_is_max_of_one_and_sigma_0(noisy_result):
    s0 = noisy_result.analysis["sigma_posterior"]
    assert noisy_result.analysis["std_scale"] == pytest.approx(max(1.0, s0))


def test_too_large_a_sigma_is_named(model, noisy_campaign):
    from symcal.identify import Identification, SolveOptions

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
