"""Only a calibration is called a calibration: the verdict, unit hints, --force."""

import json

import numpy as np
import pytest

from symcal.measurements.campaign import Campaign
from symcal.measurements.campaign_csv import campaign_to_csv
from symcal.measurements.checks import campaign_warnings, likely_unit_mistakes
from symcal.cli.main import main
from symcal.fit.identify import Identification, SolveOptions, verdict_of
from symcal.sim.simulate import SimulationSettings, simulate_campaign
from symcal.sim.truth import paper_deviations


def _solve(tmp_path, campaign, *extra):
    data, out, model_out = tmp_path / "c.csv", tmp_path / "r.json", tmp_path / "cal.toml"
    campaign_to_csv(campaign, data)
    rc = main(["solve", "--model", "tx60", "--data", str(data), "--out", str(out),
               "--model-out", str(model_out), "--quiet", *extra])
    return rc, json.loads(out.read_text()), model_out


def test_good_campaign_is_calibrated(tmp_path, noisy_campaign):
    rc, r, model_out = _solve(tmp_path, noisy_campaign[0])
    assert rc == 0 and r["verdict"] == "calibrated" and model_out.exists()
    assert list(r)[:4] == ["success", "status", "verdict", "verdict_reason"]


def test_radians_is_a_poor_fit_named_as_radians(tmp_path, noisy_campaign, capsys):
    c = noisy_campaign[0]
    rad = Campaign(c.kind, c.group, np.radians(c.q), c.xyz, c.length, c.line, c.source)
    rc, r, model_out = _solve(tmp_path, rad)
    err = capsys.readouterr().err
    assert rc == 1 and r["success"] is True and r["verdict"] == "poor fit"
    assert "radians?" in r["verdict_reason"] and "radians?" in err
    assert not model_out.exists()


def test_point_only_without_bounds_is_not_identifiable(tmp_path, model):
    c = simulate_campaign(model, None, SimulationSettings(n_pairs=0, seed=5))[0]
    rc, r, model_out = _solve(tmp_path, c, "--no-bounds")
    assert rc == 1 and r["verdict"] == "not identifiable"
    assert "length scale is free" in r["verdict_reason"]
    assert not model_out.exists()


def test_point_only_with_bounds_is_not_identifiable_either(tmp_path, model):
    c = simulate_campaign(model, None, SimulationSettings(n_pairs=0, seed=5))[0]
    rc, r, model_out = _solve(tmp_path, c)
    assert rc == 1 and r["verdict"] == "not identifiable" and "rank 21 of 22" in r["verdict_reason"]
    assert not model_out.exists()


def test_model_that_does_not_fit_is_a_poor_fit(tmp_path, model):
    """The true d4 is 20 mm off, four times the bound: the bounded fit cannot follow."""
    devs = {**paper_deviations(), "d4": 20.0}
    c = simulate_campaign(model, devs, SimulationSettings(seed=6))[0]
    rc, r, model_out = _solve(tmp_path, c)
    assert rc == 1 and r["verdict"] == "poor fit" and "sigma factor" in r["verdict_reason"]
    assert not model_out.exists()


def test_force_writes_and_says_so(tmp_path, noisy_campaign, capsys):
    c = noisy_campaign[0]
    rad = Campaign(c.kind, c.group, np.radians(c.q), c.xyz, c.length, c.line, c.source)
    rc, r, model_out = _solve(tmp_path, rad, "--force")
    assert rc == 1 and model_out.exists()
    assert model_out.read_text().startswith("# FORCED: the verdict of this solve is 'poor fit'")
    assert "--force" in capsys.readouterr().err


def test_verdict_precedence():
    base = dict(success=True, status="Solve_Succeeded", rank=22, n_free=22, unidentifiable="",
                has_scale=True, bounded=True, sigma_factor=1.0, max_sigma_factor=3.0,
                n_at_bound=0, n_identified=22, hints=[])
    assert verdict_of(**base)[0] == "calibrated"
    assert verdict_of(**{**base, "success": False})[0] == "not converged"
    assert verdict_of(**{**base, "rank": 21})[0] == "not identifiable"
    assert verdict_of(**{**base, "has_scale": False, "bounded": False})[0] == "not identifiable"
    assert verdict_of(**{**base, "sigma_factor": 3.5})[0] == "poor fit"
    assert verdict_of(**{**base, "max_sigma_factor": 4.0, "sigma_factor": 3.5})[0] == "calibrated"
    assert verdict_of(**{**base, "n_at_bound": 12})[0] == "poor fit"
    v, why = verdict_of(**{**base, "sigma_factor": 9.0, "hints": ["radians?"]})
    assert v == "poor fit" and why.endswith("Likely cause: radians?.")


def test_metres_hint_and_suspicious_rows(model, noisy_campaign):
    c = noisy_campaign[0]
    metres = Campaign(c.kind, c.group, c.q, c.xyz / 1000.0, c.length, c.line, c.source)
    assert any("metres?" in h for h in likely_unit_mistakes(model, metres))
    assert likely_unit_mistakes(model, c) == []
    assert campaign_warnings(model, c) == []
    rows = np.r_[np.arange(c.n_rows), [0, 1]]
    dup = c.subset(rows)
    q = np.array(dup.q)
    q[5, 2] = 150.0  # joint 3 limit is +-142.5
    xyz = np.array(dup.xyz)
    xyz[7, 2] = -150.0
    bad = Campaign(dup.kind, dup.group, q, xyz, dup.length, dup.line, dup.source)
    w = " | ".join(campaign_warnings(model, bad))
    assert "2 duplicated row(s)" in w
    assert f"line {int(c.line[5])}: q3 = 150 deg" in w
    assert "stand-off z <= 0" in w


def test_duplicates_are_warned_in_the_result(model, noisy_campaign):
    c = noisy_campaign[0]
    dup = c.subset(np.r_[np.arange(c.n_rows), np.flatnonzero(c.kind == "point")[:3]])
    r = Identification(model, dup).solve(SolveOptions())
    assert any("duplicated" in w for w in r.warnings)


@pytest.mark.parametrize("rows", [200, 2000, 20000])
def test_convergence_does_not_depend_on_size(model, rows):
    """The defect: 20,000 rows stalled at IPOPT's absolute tolerance (max_iter after
    minutes); with the objective scaled by the residual count it converges like 200."""
    c = simulate_campaign(model, None, SimulationSettings(poses_per_sphere=rows // 4, seed=1))[0]
    r = Identification(model, c).solve(SolveOptions())
    assert r.success and r.verdict == "calibrated" and r.solver["iterations"] < 40
