"""Tracker rows beside camera or contact rows: one identification solves them all.

The truth: the TX60 with random deviations; its camera, contact and tracker rows are
simulated on the true robot (the tracker rows by the plain-numpy reference FK). The mixed
solve must put every identified parameter within 3 std of the truth, and see what neither
kind sees alone: the tool (tracker rows absorb it) with the length scale (camera rows
without gauges lack it).
"""

from __future__ import annotations

import numpy as np

from symcal.fit.identify import Identification
from symcal.kinematics.chain import params_to_internal
from symcal.kinematics.model_toml import load_model
from symcal.kinematics.reference import fk_numpy
from symcal.measurements.campaign import Campaign
from symcal.sim.simulate import SimulationSettings, simulate_campaign
from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                target_nest, tracker_campaign_from_flanges)
from symcal.sim.truth import random_deviations


def _tracker_rows(m, true, n_poses, seed):
    rng = np.random.default_rng(seed)
    q = random_joint_angles(m, n_poses, rng)
    p = params_to_internal(true.nominal_vector(), m.n_joints + 1)
    flange = np.asarray(true.base) @ fk_numpy(np.radians(q), p, tool=False)
    return tracker_campaign_from_flanges(q, flange, place_stations(1, 2500.0, rng),
                                         target_nest(2, rng), TrackerSettings(), rng)


def _joined(a: Campaign, b: Campaign) -> Campaign:
    n = a.n_rows + b.n_rows
    quat = None
    if a.quat is not None or b.quat is not None:
        quat = np.full((n, 4), np.nan)
        for off, c in ((0, a), (a.n_rows, b)):
            if c.quat is not None:
                quat[off:off + c.n_rows] = c.quat
    c = Campaign(np.r_[a.kind, b.kind], np.r_[a.group, b.group], np.r_[a.q, b.q],
                 np.r_[a.xyz, b.xyz], np.r_[a.length, b.length], np.arange(2, n + 2),
                 "<mixed>", None, quat)
    c.validate(a.q.shape[1])
    return c


def _check(m, true, r, n_kinds):
    assert r.success and r.verdict == "calibrated", r.verdict_reason
    assert set(r.parameters) == set(m.identified)  # nothing dropped: the other rows see the tool
    z = {n: (e["identified"] - true.value(n)) / e["std"] for n, e in r.parameters.items()}
    assert max(abs(v) for v in z.values()) < 3.0, z
    assert r.instruments["stations"] and len(r.instruments["targets"]) == 2
    assert sum(r.residuals[k] is not None for k in ("point_rms_mm", "contact_rms_mm",
                                                   "tracker_rms_mm")) == n_kinds


def test_tracker_and_point_rows_in_one_solve():
    m = load_model("tx60")
    devs = random_deviations(m, np.random.default_rng(3))
    true = m.with_deviations(devs)
    cam, _ = simulate_campaign(m, devs, SimulationSettings(n_spheres=3, poses_per_sphere=25,
                                                           n_pairs=0, seed=4))
    c = _joined(cam, _tracker_rows(m, true, 40, 5))
    r = Identification(m, c).solve()
    _check(m, true, r, 2)
    # the camera rows alone have no length scale: the tracker rows give it
    alone = Identification(m, cam).solve()
    assert any("length scale" in w for w in alone.warnings)
    assert not any("length scale" in w for w in r.warnings)


def test_tracker_and_contact_rows_in_one_solve():
    from symcal.analysis.selection import synthetic_contact_campaign

    # a ball centre has no orientation and the targets absorb the tool: alpha7, beta7 are
    # seen by neither kind (the full set is 'not identifiable', naming them)
    m = load_model("tx60")
    m = m.with_identified([n for n in m.identified if n not in ("alpha7", "beta7")])
    devs = random_deviations(m, np.random.default_rng(7))
    true = m.with_deviations(devs)
    con = synthetic_contact_campaign(true, n_positions=2, rows=25, spacing=50.0, seed=8,
                                     sigma=0.01)
    con = con.subset(np.flatnonzero(con.kind == "contact"))  # the spacings' plate unknown
    c = _joined(con, _tracker_rows(m, true, 40, 9))
    from symcal.fit.options import SolveOptions
    r = Identification(m, c).solve(SolveOptions(sigma_contact=0.01,
                                                estimate_sigma_contact=False))
    _check(m, true, r, 2)


def test_cli_solves_and_analyzes_a_mixed_campaign(tmp_path, capsys):
    from symcal.cli.main import main
    from symcal.fit.result import result_from_json
    from symcal.measurements.campaign_csv import campaign_to_csv

    m = load_model("tx60")
    devs = random_deviations(m, np.random.default_rng(3))
    cam, _ = simulate_campaign(m, devs, SimulationSettings(n_spheres=3, poses_per_sphere=25,
                                                           n_pairs=0, seed=4))
    campaign_to_csv(_joined(cam, _tracker_rows(m, m.with_deviations(devs), 40, 5)),
                    tmp_path / "mixed.csv")
    assert main(["solve", "--model", "tx60", "--data", str(tmp_path / "mixed.csv"), "--out",
                 str(tmp_path / "r.json"), "--quiet"]) == 0
    r = result_from_json(tmp_path / "r.json")
    assert set(r.spheres) == set(cam.group[cam.kind == "point"])
    assert set(r.instruments["targets"]) == {"T1", "T2"}
    assert r.residuals["point_rms_mm"] > 0 and r.residuals["tracker_rms_mm"] > 0
    assert main(["analyze", "--model", "tx60", "--data", str(tmp_path / "mixed.csv"),
                 "--result", str(tmp_path / "r.json")]) == 0
    assert f"rank {len(m.identified)}" in capsys.readouterr().out.replace("rank:", "rank")
