"""Prismatic joints: T = Rz(theta) Tz(d + q) Tx(a) Rx(alpha) Ry(beta), q in mm.

Checked against the plain-numpy reference FK; the model TOML's ``type``; the
numerical IK; and a tracker campaign of a TX60 on a linear rail (truth by the
reference FK): every parameter within 3 std, held-out error within 10%.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from symcal.errors import InputError, ModelError
from symcal.fit.identify import Identification
from symcal.kinematics.chain import Chain, params_to_internal
from symcal.kinematics.ik import closed_form_problem
from symcal.kinematics.model_toml import load_model, model_to_toml
from symcal.kinematics.numik import NumericalIK
from symcal.kinematics.reference import fk_numpy
from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                target_nest, tracker_campaign_from_flanges)
from symcal.sim.truth import random_deviations
from symcal.use.tracker_eval import tracker_position_errors

RAIL = Path(__file__).resolve().parents[1] / "models" / "tx60_rail.toml"


def _reference_flange(model):
    p = params_to_internal(model.nominal_vector(), model.n_joints + 1)
    pr = np.array(model.prismatic)

    def flange(q):  # the reference takes radians for revolute joints, mm for prismatic
        qi = np.where(pr, q, np.radians(q))
        return np.asarray(model.base) @ fk_numpy(qi, p, tool=False, prismatic=pr)
    return flange


def test_chain_matches_reference_and_moves_along_the_rail():
    m = load_model(RAIL)
    assert m.prismatic == (True,) + (False,) * 6 and m.is_prismatic(1)
    q = random_joint_angles(m, 20, np.random.default_rng(0))
    T = Chain(m).flange_pose(q)
    np.testing.assert_allclose(T, _reference_flange(m)(q), atol=1e-9)
    q2 = q.copy()
    q2[:, 0] += 250.0  # mm along the rail: a pure translation along the base's x
    d = Chain(m).flange_pose(q2) - T
    np.testing.assert_allclose(d[:, :3, 3], np.tile([250.0, 0, 0], (20, 1)), atol=1e-9)
    np.testing.assert_allclose(d[:, :3, :3], 0.0, atol=1e-12)


def test_model_toml_round_trip_and_bad_type(tmp_path):
    m = load_model(RAIL)
    model_to_toml(m, tmp_path / "r.toml")
    back = load_model(tmp_path / "r.toml")
    assert back.joint_types == m.joint_types and back.identified == m.identified
    np.testing.assert_array_equal(back.nominal, m.nominal)
    bad = RAIL.read_text().replace('type = "prismatic"', 'type = "linear"')
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(ModelError, match=r"link\[1\]\.type"):
        load_model(tmp_path / "bad.toml")


def test_closed_form_ik_refuses_and_numerical_ik_reaches():
    m = load_model(RAIL)
    assert closed_form_problem(m) is not None
    six = load_model("tx60")
    from dataclasses import replace
    assert "prismatic" in closed_form_problem(replace(six, joint_types=("prismatic",) +
                                                      ("revolute",) * 5))
    rng = np.random.default_rng(1)
    q = random_joint_angles(m, 8, rng)
    T = Chain(m).tool_pose(q)
    seeds = q + np.r_[[40.0], np.full(6, 5.0)] * rng.normal(size=q.shape)
    q_ik, ok = NumericalIK(Chain(m)).refine(np.clip(seeds, m.limits[:, 0], m.limits[:, 1]), T,
                                            form="pose")
    assert ok.mean() >= 0.75
    np.testing.assert_allclose(Chain(m).tool_pose(q_ik[ok])[:, :3, 3], T[ok, :3, 3], atol=1e-6)


@pytest.mark.parametrize("kind,n_st", [("tracker", 1), ("tracker", 2), ("tracker_pose", 1)])
def test_rail_tracker_recovers_truth(kind, n_st):
    m = load_model(RAIL)
    true = m.with_deviations(random_deviations(m, np.random.default_rng(5)))
    rng = np.random.default_rng(7)
    per, n_tg = 90, 2
    q = random_joint_angles(m, per * n_st, rng)
    stations = place_stations(n_st, 2500.0, rng)
    offsets = target_nest(n_tg, rng)
    orient = [np.eye(3), np.eye(3)[[1, 2, 0]]] if kind == "tracker_pose" else None
    c = tracker_campaign_from_flanges(q, _reference_flange(true)(q), stations, offsets,
                                      TrackerSettings(kind=kind), rng, orient,
                                      np.repeat(np.arange(n_st), per))
    train = (np.arange(c.n_rows) // n_tg) % per < 60
    r = Identification(m, c.subset(np.flatnonzero(train))).solve()
    assert r.verdict == "calibrated", r.verdict_reason
    z = {n: (e["identified"] - true.value(n)) / e["std"] for n, e in r.parameters.items()}
    assert max(abs(v) for v in z.values()) < 3.0, z
    held = c.subset(np.flatnonzero(~train))
    fit = tracker_position_errors(m.with_deviations(r.deviations()), r.instruments, held)
    truth = {"stations": {f"S{k + 1}": {"rotation": R, "translation_mm": t}
                          for k, (R, t) in enumerate(stations)},
             "targets": {f"T{j + 1}": {"offset_mm": o} for j, o in enumerate(offsets)}}
    own = tracker_position_errors(true, truth, held)
    assert np.sqrt(np.mean(fit ** 2)) <= 1.10 * np.sqrt(np.mean(own ** 2))


def test_joint_error_terms_only_on_revolute_joints():
    from symcal.analysis.nongeometric import parse_mode, with_terms

    m = load_model(RAIL)
    with pytest.raises(InputError, match="prismatic"):
        m.with_terms(["h1s1"])
    assert m.with_terms(["h2s1"]).terms == {"h2s1": 0.0}
    h1 = with_terms(m, parse_mode("h1"))  # every revolute joint, not the rail
    assert sorted(h1.terms) == sorted(f"h{j}{k}1" for j in range(2, 8) for k in "sc")
