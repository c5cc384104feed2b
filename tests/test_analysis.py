import json

import numpy as np
import pytest

from symcal.analysis.identifiability import (AnalysisSettings, analyze_campaign,
    eliminate_nuisance, observability_indices, scale_columns, spectrum)
from symcal.analysis.base import base_parameters
from symcal.cli.main import main
from symcal.errors import InputError
from symcal.fit.identify import Identification
from symcal.sim.simulate import SimulationSettings, add_noise, simulate_campaign

ALL_JOINTS = [f"{k}{i}" for i in range(1, 6) for k in ("theta", "d", "a", "alpha", "beta")] + \
    ["theta7", "a7", "alpha7", "beta7"]


@pytest.fixture(scope="module")
def point_only(model):
    return simulate_campaign(model, None, SimulationSettings(n_pairs=0, seed=21))[0]


def test_point_only_rank_21_scale_direction(model, point_only):
    a = analyze_campaign(model, point_only)
    assert a["n_parameters"] == 22 and a["rank"] == 21
    assert len(a["unidentifiable"]) == 1
    d = a["unidentifiable"][0]
    assert set(list(d["direction"])[:2]) == {"a2", "d4"}
    assert "length scale" in d["meaning"]
    assert a["std"]["a2"] is None and a["std"]["d4"] is None


def test_with_distances_full_rank(model, noisy_campaign):
    a = analyze_campaign(model, noisy_campaign[0])
    assert a["rank"] == 22 and a["unidentifiable"] == []
    assert all(v is not None for v in a["std"].values())
    assert set(a) >= {"n_parameters", "rank", "condition_number", "singular_values",
                      "unidentifiable", "base_parameters", "observability", "std",
                      "correlated_pairs"}


def test_base_parameters_match_table1(model, noisy_campaign):
    """All five parameters of joints 1-5 (plus the tool's four): the redundant set is
    the bold zeros of the paper's Table 1: theta1, d1 (base), d2 (parallel joints 2, 3)
    and beta of every non-parallel joint."""
    a = analyze_campaign(model.with_identified(ALL_JOINTS), noisy_campaign[0])
    b = a["base_parameters"]
    assert sorted(b["redundant"]) == sorted(["theta1", "d1", "beta1", "d2", "beta3", "beta4",
                                             "beta5"])
    assert b["base"] == list(model.identified)  # exactly the paper's 22
    assert b["qr_rank"] == 22 and a["rank"] == 22
    assert b["redundant"]["theta1"] == {} and b["redundant"]["d1"] == {}
    assert b["redundant"]["d2"] == pytest.approx({"d3": 1.0}, abs=1e-9)
    assert b["redundant"]["beta3"] == pytest.approx({"theta3": 1.0}, abs=1e-9)
    assert b["redundant"]["beta4"] == pytest.approx({"theta4": -1.0}, abs=1e-9)


def test_base_parameters_toy():
    # Columns: p0, p1 = 1.5 p0 (dependent), p2 independent, p3 zero.
    rng = np.random.default_rng(0)
    J = rng.normal(size=(30, 4))
    J[:, 1] = 1.5 * J[:, 0]
    J[:, 3] = 0
    b = base_parameters(J, ["a1", "d1", "alpha1", "beta1"])
    # d is less preferred than a, so d1 is the redundant one of the pair.
    assert b["base"] == ["a1", "alpha1"]
    assert b["redundant"]["d1"] == pytest.approx({"a1": 1.5})
    assert b["redundant"]["beta1"] == {}


def test_observability_hand_values():
    J = np.zeros((3, 3))
    J[0, 0], J[1, 1], J[2, 2] = 4.0, 2.0, 1.0
    s, rank, cond, _ = spectrum(J)
    np.testing.assert_allclose(s, [4, 2, 1])
    assert rank == 3 and cond == 4.0
    o = observability_indices(s, m=3)
    assert o["O1"] == pytest.approx(2.0 / np.sqrt(3))       # (4*2*1)^(1/3) / sqrt(3)
    assert o["O2"] == pytest.approx(0.25)                    # 1 / 4
    assert o["O3"] == pytest.approx(1.0)
    assert o["O4"] == pytest.approx(0.25)                    # 1^2 / 4
    assert o["O5"] == pytest.approx(1.0 / (1 / 4 + 1 / 2 + 1))
    assert observability_indices([3.0, 0.0], 2) == {f"O{k}": 0.0 for k in range(1, 6)}


def test_observability_under_scaling():
    rng = np.random.default_rng(1)
    J = rng.normal(size=(50, 5))
    s = np.linalg.svd(J, compute_uv=False)
    o = observability_indices(s, 50)
    o3 = observability_indices(3 * s, 50)
    assert o3["O1"] == pytest.approx(3 * o["O1"])   # O1 scales with J
    assert o3["O2"] == pytest.approx(o["O2"])       # O2 is scale invariant
    # A change of units (one column x 1000) changes the raw indices ...
    Ju = J.copy()
    Ju[:, 2] *= 1000
    su = np.linalg.svd(Ju, compute_uv=False)
    assert observability_indices(su, 50)["O2"] < 0.1 * o["O2"]
    # ... but not those of the unit-norm scaled Jacobian.
    sn = np.linalg.svd(scale_columns(J, "norm")[0], compute_uv=False)
    snu = np.linalg.svd(scale_columns(Ju, "norm")[0], compute_uv=False)
    for k in ("O1", "O2", "O3", "O4", "O5"):
        assert observability_indices(snu, 50)[k] == pytest.approx(observability_indices(sn, 50)[k])


def test_eliminate_nuisance_is_schur_complement():
    rng = np.random.default_rng(2)
    J = rng.normal(size=(40, 6))
    Jr = eliminate_nuisance(J, 4)
    H = J.T @ J
    schur = H[:4, :4] - H[:4, 4:] @ np.linalg.solve(H[4:, 4:], H[4:, :4])
    np.testing.assert_allclose(Jr.T @ Jr, schur, rtol=1e-10, atol=1e-10)


def test_predicted_std_matches_monte_carlo(model):
    """Predicted std within 15% of the spread of 200 noise draws on the same poses."""
    clean, _ = simulate_campaign(model, None, SimulationSettings(sigma=0, sigma_z=0, seed=2))
    a = analyze_campaign(model, clean, settings=AnalysisSettings(sigma=0.02))
    ident = Identification(model, clean)
    rng = np.random.default_rng(1)
    devs = []
    for _ in range(200):
        r = ident.solve(xyz=add_noise(clean, 0.02, 0.05, rng))
        assert r.success
        devs.append(list(r.deviations().values()))
    spread = np.std(devs, axis=0, ddof=1)
    ratio = np.array([a["std"][n] for n in ident.names]) / spread
    assert np.all(np.abs(ratio - 1) <= 0.15), dict(zip(ident.names, ratio.round(3)))


def test_at_result_uses_posterior_sigma(model, noisy_campaign, noisy_result):
    """At a result: the solve's sigmas and its max(1, sigma_0) scale, so the same std."""
    a = analyze_campaign(model, noisy_campaign[0], noisy_result)
    post = noisy_result.analysis["sigma_posterior"]
    assert a["settings"]["sigma_mm"] == pytest.approx(0.02)
    assert a["settings"]["std_scale"] == pytest.approx(max(1.0, post))
    for n, sd in a["std"].items():
        assert sd == pytest.approx(noisy_result.parameters[n]["std"], rel=1e-9)


def test_correlated_pairs_and_tool_std(model, noisy_campaign):
    a = analyze_campaign(model, noisy_campaign[0])
    for p in a["correlated_pairs"]:
        assert abs(p["rho"]) > 0.9
        names = a["correlation"]["names"]
        i, j = names.index(p["a"]), names.index(p["b"])
        assert a["correlation"]["matrix"][i][j] == pytest.approx(p["rho"])
    t = a["tool_position_std"]
    assert 0 < t["rms_mm"] <= t["max_mm"] < 0.2


def test_bad_inputs(model, noisy_campaign):
    with pytest.raises(InputError, match="identifies no parameter"):
        analyze_campaign(model.with_identified([]), noisy_campaign[0])
    with pytest.raises(InputError, match="rank 0"):
        analyze_campaign(model.with_identified(["theta1", "d1"]), noisy_campaign[0])
    with pytest.raises(InputError, match="scaling"):
        analyze_campaign(model, noisy_campaign[0], settings=AnalysisSettings(scaling="bogus"))


def test_cli_analyze(tmp_path, capsys, noisy_campaign):
    from symcal.measurements.campaign_csv import campaign_to_csv
    campaign_to_csv(noisy_campaign[0], tmp_path / "c.csv")
    code = main(["analyze", "--model", "tx60", "--data", str(tmp_path / "c.csv"),
                 "--json", str(tmp_path / "a.json"), "--plot", str(tmp_path / "a.png"),
                 "--scaling", "range"])
    assert code == 0
    out = capsys.readouterr().out
    assert "rank 22 of 22" in out and "base parameters (22)" in out
    a = json.loads((tmp_path / "a.json").read_text())
    assert a["rank"] == 22 and set(a["observability"]) == {"O1", "O2", "O3", "O4", "O5"}
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "e.csv").write_text("kind,group,q1,q2,q3,q4,q5,q6,x,y,z,length\n")
    assert main(["analyze", "--model", "tx60", "--data", str(tmp_path / "e.csv")]) == 2
    assert "header only" in capsys.readouterr().err


MUKCA_URDF = __import__("pathlib").Path(__file__).resolve().parents[2] / "shared" / "data" \
    / "mukca" / "urdf" / "iiwa14.urdf"


@pytest.mark.skipif(not MUKCA_URDF.is_file(), reason="../shared/data/mukca not present")
def test_a_weak_parameter_is_held_by_the_prior_at_the_nominal():
    """The iiwa 14 with a ball on its last axis: urdf import keeps a6 as weak (unseen at the
    drawing's exact geometry). analyze at the nominal says so and gives the prior's std, as
    the solve holds it; without a prior the direction stays unbounded."""
    from dataclasses import replace

    from symcal.analysis.selection import select_identified, synthetic_contact_campaign
    from symcal.robots.urdf import model_from_urdf

    full, _ = model_from_urdf(MUKCA_URDF, "ball_link")
    model, b = select_identified(full)
    assert "a6" in b["weak"]
    camp = synthetic_contact_campaign(model, n_positions=3, rows=20, seed=0, sigma=0.05)
    a = analyze_campaign(model, camp)
    assert a["rank"] == a["n_parameters"] - 1 and "a6" in a["held_by_prior"]
    sd = a["std"]["a6"]
    assert sd is not None and 0.3 * model.prior["a6"] < sd <= model.prior["a6"] * (1 + 1e-9)
    free = analyze_campaign(replace(model, prior={}), camp)
    assert free["held_by_prior"] == [] and free["std"]["a6"] is None
