"""The information layer: null spaces with invisible columns, covariance, tool-position std."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from symcal.analysis.identifiability import analyze_campaign
from symcal.fit.identify import Identification, SolveOptions, initial_sphere_centres
from symcal.fit.information import decompose, eliminate_nuisance, null_directions

EVERY = [f"{k}{i}" for i in range(1, 8) for k in ("theta", "d", "a", "alpha", "beta")]
ALL_JOINTS = [f"{k}{i}" for i in range(1, 6) for k in ("theta", "d", "a", "alpha", "beta")] + \
    ["theta7", "a7", "alpha7", "beta7"]


def _robot_jacobian(model, campaign):
    """Whitened robot Jacobian [per mm, per deg] with the sphere centres eliminated."""
    ident = Identification(model, campaign)
    C0 = initial_sphere_centres(ident.chain, campaign)
    data = ident._data(campaign.xyz, np.ones(campaign.n_rows, bool), SolveOptions(), C0)
    _, _, J = ident.residuals_and_jacobian(np.zeros(ident.nx), data)
    J[:, :ident.nid] /= ident.x_to_file
    return eliminate_nuisance(J, ident.nid), list(ident.names)


def _check_null_basis(Jr, dec, rtol=1e-4):
    n = Jr.shape[1]
    N = dec.null
    assert N.shape == (n, n - dec.rank)
    np.testing.assert_allclose(N.T @ N, np.eye(N.shape[1]), atol=1e-10)
    # Every direction is a null vector of J: |J v| is below the rank tolerance
    # relative to the largest singular value of J in parameter units.
    s_max = np.linalg.norm(Jr, 2)
    for i in range(N.shape[1]):
        assert np.linalg.norm(Jr @ N[:, i]) <= rtol * s_max


@pytest.fixture(scope="module")
def every_parameter(model, noisy_campaign):
    return _robot_jacobian(model.with_identified(EVERY), noisy_campaign[0])


def test_joint1_marked_names_theta1_and_d1_only(model, noisy_campaign):
    """theta1, d1, a1, alpha1 marked: the two invisible ones are directions of their own."""
    m = model.with_identified(list(model.identified) + ["theta1", "d1"])
    a = analyze_campaign(m, noisy_campaign[0])
    assert a["rank"] == 22 and a["n_parameters"] == 24
    dirs = a["unidentifiable"]
    assert [d["direction"] for d in dirs] == [{"theta1": 1.0}, {"d1": 1.0}]
    assert all(d["not_seen"] and "not seen" in d["meaning"] for d in dirs)
    assert a["std"]["theta1"] is None and a["std"]["a2"] is not None
    assert a["tool_position_std"]["rms_mm"] is None  # theta1 turns the whole arm
    Jr, _ = _robot_jacobian(m, noisy_campaign[0])
    _check_null_basis(Jr, decompose(Jr))


def test_all_joint_parameters_give_seven_true_null_vectors(model, noisy_campaign):
    m = model.with_identified(ALL_JOINTS)
    a = analyze_campaign(m, noisy_campaign[0])
    assert a["n_parameters"] == 29 and a["rank"] == 22 and len(a["unidentifiable"]) == 7
    not_seen = [next(iter(d["direction"])) for d in a["unidentifiable"] if d["not_seen"]]
    assert set(not_seen) >= {"theta1", "d1"}
    Jr, names = _robot_jacobian(m, noisy_campaign[0])
    dec = decompose(Jr)
    _check_null_basis(Jr, dec)
    # The null space is exactly the regrouping of the redundant parameters of
    # Table 1: d2 = d3, beta3 = theta3, beta4 = -theta4, beta5 = theta5 (+ base).
    basis_rank = np.linalg.matrix_rank(dec.null, tol=1e-8)
    assert basis_rank == 7


def test_distance_only_rank_10_and_unbounded_tool_std(model, noisy_campaign):
    c = noisy_campaign[0]
    dist = c.subset(np.flatnonzero(c.kind == "distance"))
    a = analyze_campaign(model, dist)
    assert a["rank"] == 10 and len(a["unidentifiable"]) == 12
    t = a["tool_position_std"]
    assert t["rms_mm"] is None and t["max_mm"] is None and t["n_unbounded"] == t["n_poses"]
    assert "unbounded" in t["note"]
    Jr, _ = _robot_jacobian(model, dist)
    _check_null_basis(Jr, decompose(Jr))


def test_full_rank_campaign_has_bounded_tool_std(model, noisy_campaign):
    t = analyze_campaign(model, noisy_campaign[0])["tool_position_std"]
    assert t["n_unbounded"] == 0 and 0 < t["rms_mm"] <= t["max_mm"] < 0.2


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.integers(0, 34), min_size=1, max_size=35, unique=True))
def test_random_column_subsets(every_parameter, cols):
    """Any subset of the 35 parameters: n - rank orthonormal true null vectors."""
    Jr_all, names = every_parameter
    cols = sorted(cols)
    Jr = Jr_all[:, cols]
    dec = decompose(Jr)
    _check_null_basis(Jr, dec)
    dirs = null_directions(dec, [names[c] for c in cols])
    assert len(dirs) == len(cols) - dec.rank
    for d in dirs:
        assert all(np.isfinite(v) for v in d["direction"].values())
        if d["not_seen"]:
            j = cols[[names[c] for c in cols].index(next(iter(d["direction"])))]
            assert np.linalg.norm(Jr_all[:, j]) <= 1e-9 * np.linalg.norm(Jr_all, axis=0).max()


def test_dead_column_toy():
    rng = np.random.default_rng(1)
    J = rng.normal(size=(20, 4))
    J[:, 2] = 0.0
    J[:, 3] = 2.0 * J[:, 0]
    dec = decompose(J)
    assert dec.rank == 2 and dec.dead.tolist() == [False, False, True, False]
    np.testing.assert_allclose(dec.null[:, 0], [0, 0, 1, 0], atol=1e-15)
    v = dec.null[:, 1]
    np.testing.assert_allclose(np.abs(v), np.array([2, 0, 0, 1]) / np.sqrt(5), atol=1e-12)
    assert dec.in_null.tolist() == [True, False, True, True]
