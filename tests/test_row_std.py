"""Per-row std columns: read and written, checked, and weighted by the solve."""

import numpy as np
import pytest

from symcal.errors import CampaignError
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import load_model
from symcal.measurements.campaign import Campaign
from symcal.measurements.campaign_csv import campaign_from_csv, campaign_to_csv
from symcal.sim.simulate import SimulationSettings, simulate_campaign
from symcal.vision.detect import Measurement
from symcal.vision.measure import campaign_from_measurements


@pytest.fixture(scope="module")
def tx60():
    model = load_model("tx60")
    c, _ = simulate_campaign(model, None, SimulationSettings(seed=4, poses_per_sphere=20,
                                                              n_pairs=6))
    return model, c


def _with_std(c, s_xy, s_z=np.nan):
    std = np.column_stack([np.broadcast_to(s_xy, c.n_rows), np.broadcast_to(s_z, c.n_rows)])
    return Campaign(c.kind, c.group, c.q, c.xyz, c.length, c.line, c.source, std)


def test_std_columns_round_trip(tmp_path, tx60):
    _, c = tx60
    rng = np.random.default_rng(0)
    s = _with_std(c, rng.uniform(0.001, 0.01, c.n_rows), rng.uniform(0.01, 0.1, c.n_rows))
    path = tmp_path / "c.csv"
    campaign_to_csv(s, path)
    assert path.read_text().splitlines()[0].endswith("x,y,z,length,std_xy,std_z")
    back = campaign_from_csv(path, 6)
    np.testing.assert_array_equal(back.std, s.std)
    np.testing.assert_array_equal(back.xyz, c.xyz)
    campaign_to_csv(c, tmp_path / "plain.csv")  # no std: the plain header, as before
    assert (tmp_path / "plain.csv").read_text().splitlines()[0].endswith("z,length")
    assert campaign_from_csv(tmp_path / "plain.csv", 6).std is None


@pytest.mark.parametrize("row, message, col", [
    ("point,S1,0,0,0,0,0,0,1,2,150,,-0.01,", "std_xy must be >= 0", 13),
    ("point,S1,0,0,0,0,0,0,1,2,150,,abc,", "std_xy: 'abc' is not a number", 13),
    ("contact,P1,0,0,0,0,0,0,0,0,0,,0.01,", "std_xy is for point and distance rows", 13),
])
def test_std_column_errors_name_line_and_column(tmp_path, row, message, col):
    path = tmp_path / "bad.csv"
    path.write_text("kind,group,q1,q2,q3,q4,q5,q6,x,y,z,length,std_xy,std_z\n" + row + "\n")
    with pytest.raises(CampaignError) as exc:
        campaign_from_csv(path, 6)
    assert message in str(exc.value) and exc.value.line == 2 and exc.value.column == col


def test_a_constant_row_std_is_a_wider_sigma(tx60):
    """std_xy = s on every row under sigma gives the solve of sqrt(sigma^2 + s^2) exactly."""
    model, c = tx60
    sigma, s = 0.02, 0.015
    a = Identification(model, _with_std(c, s)).solve(SolveOptions(sigma_point=sigma))
    wide = np.hypot(sigma, s)
    b = Identification(model, c).solve(SolveOptions(sigma_point=wide))
    for name, p in a.parameters.items():
        assert p["deviation"] == pytest.approx(b.parameters[name]["deviation"], abs=1e-9)
        assert p["std"] == pytest.approx(b.parameters[name]["std"], rel=1e-6)
    assert a.residuals["point_rms_mm"] == pytest.approx(b.residuals["point_rms_mm"], rel=1e-9)
    assert a.analysis["sigma_posterior"] == pytest.approx(b.analysis["sigma_posterior"], rel=1e-6)


def test_a_row_with_a_large_std_counts_less(tx60):
    """One sphere's rows 100x less certain: its bias barely moves the fit."""
    model, c = tx60
    rng = np.random.default_rng(1)
    xyz = c.xyz + np.column_stack([rng.normal(0, 0.02, (c.n_rows, 2)), np.zeros(c.n_rows)])
    bad = c.group == "S1"
    xyz[bad, 0] += 0.5  # a 0.5 mm centring bias on every image of one sphere
    plain = Identification(model, c).solve(SolveOptions(sigma_point=0.02))
    biased = Identification(model, c.with_xyz(xyz)).solve(SolveOptions(sigma_point=0.02,
                                                                       reject_outliers=False))
    std = np.where(bad, 2.0, 0.0)
    told = Identification(model, _with_std(c.with_xyz(xyz), std)).solve(
        SolveOptions(sigma_point=0.02, reject_outliers=False))
    err = lambda r: max(abs(r.parameters[n]["deviation"] - plain.parameters[n]["deviation"])
                        for n in r.parameters if model.unit(n) == "mm")
    assert err(told) < 0.2 * err(biased)


def test_measured_campaign_carries_each_image_std():
    def m(std):
        return Measurement("ok", np.array([0.1, 0.2, 150.0]), std_xyz=np.array(std))
    results = [(f"im{i}.png", m([0.003, 0.004, 0.05 + i * 0.01])) for i in range(3)]
    poses = {f"im{i}.png": ("point", "S1", [0.0] * 6, np.nan, i + 2) for i in range(3)}
    c, missing, dropped = campaign_from_measurements(results, poses)
    np.testing.assert_allclose(c.std[:, 0], np.sqrt(0.5 * (0.003 ** 2 + 0.004 ** 2)))
    np.testing.assert_allclose(c.std[:, 1], [0.05, 0.06, 0.07])
