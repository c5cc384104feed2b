"""Tracker rows (an external instrument): CSV, closed-form start, solve against truth, held-out.

Truth: the TX60 perturbed and measured by the plain-numpy reference FK
(:mod:`symcal.kinematics.reference`), and a Panda URDF perturbed in its joint
origins and measured by yourdfpy's FK; noise 0.02 mm + 5 ppm per coordinate.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from symcal.errors import CampaignError
from symcal.fit.identify import Identification
from symcal.kinematics.chain import Chain, params_to_internal
from symcal.kinematics.model_toml import load_model
from symcal.kinematics.reference import fk_numpy
from symcal.measurements.campaign_csv import campaign_from_csv, campaign_to_csv
from symcal.measurements.tracker import (initial_tracker_frames, quaternion_from_rotation,
                                         rotation_from_quaternion)
from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                target_nest, tracker_campaign_from_flanges,
                                _random_rotation)
from symcal.sim.truth import random_deviations
from symcal.use.tracker_eval import tracker_position_errors

def _mukca():
    from symcal.cli.demo import data_path
    from symcal.errors import InputError

    try:
        return data_path("mukca")
    except InputError:
        return None


MUKCA = _mukca()
PANDA = None if MUKCA is None else MUKCA / "urdf" / "panda.urdf"


def _campaign(model, flange_fn, kind, n_st, n_tg, seed, n_train=60, n_test=30):
    """A campaign of `n_train + n_test` poses per station; returns it, the training and
    held-out rows, and the true instruments."""
    rng = np.random.default_rng(seed)
    per = n_train + n_test
    q = random_joint_angles(model, per * n_st, rng)
    station_of = np.repeat(np.arange(n_st), per)
    stations = place_stations(n_st, 2500.0, rng)
    offsets = target_nest(n_tg, rng)
    orient = [_random_rotation(rng) for _ in offsets] if kind == "tracker_pose" else None
    c = tracker_campaign_from_flanges(q, flange_fn(q), stations, offsets,
                                      TrackerSettings(kind=kind), rng, orient, station_of)
    pose = np.arange(c.n_rows) // n_tg
    train = (pose % per) < n_train
    truth = {"stations": {f"S{k + 1}": {"rotation": R, "translation_mm": t}
                          for k, (R, t) in enumerate(stations)},
             "targets": {f"T{j + 1}": {"offset_mm": o} for j, o in enumerate(offsets)}}
    return c, np.flatnonzero(train), np.flatnonzero(~train), truth


def _judge(model, true_model, c, train, test, truth, true_p=None, held_out=1.10):
    """Every identified parameter within 3 std of the truth; the held-out error within
    `held_out` of the truth's own. Returns (max |z|, held-out rms, truth's rms)."""
    r = Identification(model, c.subset(train)).solve()
    assert r.verdict == "calibrated", r.verdict_reason
    z = []
    for name, e in r.parameters.items():
        diff = e["identified"] - true_model.value(name)
        if model.is_angle(name):  # the importer may name an angle 360 deg apart
            diff = (diff + 180.0) % 360.0 - 180.0
        z.append(diff / e["std"])
    held = c.subset(test)
    fit = tracker_position_errors(model.with_deviations(r.deviations()), r.instruments, held)
    own = tracker_position_errors(true_model, truth, held, true_p)
    rms_fit, rms_own = np.sqrt(np.mean(fit ** 2)), np.sqrt(np.mean(own ** 2))
    assert np.max(np.abs(z)) < 3.0, dict(zip(r.parameters, np.round(z, 2)))
    assert rms_fit <= held_out * rms_own, (rms_fit, rms_own)
    return float(np.max(np.abs(z))), rms_fit, rms_own


def _tx60_truth(seed):
    m = load_model("tx60")
    true = m.with_deviations(random_deviations(m, np.random.default_rng(seed)))
    p = params_to_internal(true.nominal_vector(), m.n_joints + 1)

    def flange(q):  # the plain-numpy reference FK, not the CasADi chain
        return np.asarray(true.base) @ fk_numpy(np.radians(q), p, tool=False)
    return m, true, flange


@pytest.mark.parametrize("kind,n_st,n_tg", [("tracker", 1, 2), ("tracker", 2, 3),
                                            ("tracker_pose", 1, 1), ("tracker_pose", 2, 2)])
def test_tx60_tracker_recovers_truth(kind, n_st, n_tg):
    m, true, flange = _tx60_truth(11)
    c, train, test, truth = _campaign(m, flange, kind, n_st, n_tg, seed=6)
    _judge(m, true, c, train, test, truth)


def test_tx60_single_target_held_out_as_statistics_allow():
    """One target, 60 poses: 27 unknowns (18 + 3 + 6) on 180 residuals. Held-out error
    inflation is then about sqrt(1 + 27/153) = 1.085 (12 seeds: mean 1.10, 1.04-1.16), so
    10% is not a fair bound here; 20% (about 3 sd of the ratio) is."""
    m, true, flange = _tx60_truth(11)
    c, train, test, truth = _campaign(m, flange, "tracker", 1, 1, seed=5)
    _judge(m, true, c, train, test, truth, held_out=1.20)


def _perturbed_urdf(path, out, rng, mm=0.3, deg=0.05):
    """The URDF with every revolute joint's origin moved by ~`mm` and turned by ~`deg`."""
    tree = ET.parse(path)
    for j in tree.getroot().iter("joint"):
        if j.get("type") not in ("revolute", "continuous") or j.find("origin") is None:
            continue
        o = j.find("origin")
        xyz = np.array([float(v) for v in o.get("xyz", "0 0 0").split()])
        rpy = np.array([float(v) for v in o.get("rpy", "0 0 0").split()])
        o.set("xyz", " ".join(repr(float(v)) for v in xyz + rng.normal(0, mm * 1e-3, 3)))
        o.set("rpy", " ".join(repr(float(v)) for v in rpy + np.radians(rng.normal(0, deg, 3))))
    tree.write(out)
    return out


@pytest.mark.parametrize("kind,n_st", [("tracker", 1), ("tracker", 2), ("tracker_pose", 2)])
def test_panda_tracker_truth_by_yourdfpy(tmp_path, kind, n_st):
    """22 parameters; over six seeds (perturbation 3..8, campaign 8..13, one station)
    the largest |z| was 1.66-3.10 (one of six above 3, as chance gives for 22) and the
    held-out ratio 1.005-1.082: this test uses the second of them."""
    pytest.importorskip("yourdfpy")
    if PANDA is None or not PANDA.is_file():
        pytest.skip("shared/data/mukca (its Panda URDF) not present")
    from symcal.robots.urdf import model_from_urdf, urdf_fk

    nominal, _ = model_from_urdf(PANDA, "panda_link8")
    bad = _perturbed_urdf(PANDA, tmp_path / "perturbed.urdf", np.random.default_rng(4))
    true, _ = model_from_urdf(bad, "panda_link8")
    c, train, test, truth = _campaign(nominal, lambda q: urdf_fk(bad, "panda_link8", q), kind,
                                      n_st, 2, seed=9)
    # The truth's own error on held-out rows, by yourdfpy too: the flange offset of the
    # imported chain is absorbed by the target, so predict with the perturbed URDF's model.
    _judge(nominal, true, c, train, test, _truth_in_model_flange(true, bad, truth, c))


def _truth_in_model_flange(true, urdf, truth, c):
    """The true targets re-expressed in the MDH model's flange frame (yourdfpy's tip frame
    and the model's flange differ by a fixed transform)."""
    from symcal.robots.urdf import urdf_fk

    q0 = c.q[:1]
    T_tip = urdf_fk(urdf, "panda_link8", q0)[0]
    T_fl = Chain(true).flange_pose(q0)[0]
    F = np.linalg.inv(T_fl) @ T_tip
    out = {"stations": truth["stations"], "targets": {}}
    for k, v in truth["targets"].items():
        out["targets"][k] = {"offset_mm": F[:3, :3] @ v["offset_mm"] + F[:3, 3]}
    return out


def test_station_without_enough_poses_is_not_identifiable():
    m, true, flange = _tx60_truth(4)
    rng = np.random.default_rng(2)
    q = random_joint_angles(m, 62, rng)
    c = tracker_campaign_from_flanges(q, flange(q), place_stations(2, 2500.0, rng),
                                      target_nest(1, rng), TrackerSettings(), rng,
                                      station_of=np.r_[np.zeros(60, int), [1, 1]])
    r = Identification(m, c).solve()
    assert r.verdict == "not identifiable"
    assert "station 'S2'" in r.verdict_reason and "frame" in r.verdict_reason
    assert all(e["std"] is None for e in r.parameters.values())


def test_closed_form_start_recovers_frames_exactly():
    m = load_model("tx60")
    rng = np.random.default_rng(0)
    q = random_joint_angles(m, 20, rng)
    st, off = place_stations(2, 2000.0, rng), target_nest(3, rng)
    c = tracker_campaign_from_flanges(q, Chain(m).flange_pose(q), st, off,
                                      TrackerSettings(sigma=0.0, ppm=0.0), rng)
    stations, targets = initial_tracker_frames(Chain(m), c)
    for k, (R, t) in enumerate(st):
        np.testing.assert_allclose(stations[f"S{k + 1}"][0], R, atol=1e-9)
        np.testing.assert_allclose(stations[f"S{k + 1}"][1], t, atol=1e-6)
    for j, o in enumerate(off):
        np.testing.assert_allclose(targets[f"T{j + 1}"][0], o, atol=1e-6)


def test_quaternion_round_trip_against_scipy():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R = rotation_from_quaternion(q)
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()  # scipy is scalar last
    np.testing.assert_allclose(R, ref, atol=1e-12)
    back = quaternion_from_rotation(R)
    np.testing.assert_allclose(np.abs(np.sum(back * q, axis=1)), 1.0, atol=1e-12)
    assert np.all(back[:, 0] >= 0)


def _write(tmp_path, text):
    p = tmp_path / "c.csv"
    p.write_text(text)
    return p


HEAD = "kind,group,q1,q2,q3,q4,q5,q6,x,y,z,length,qw,qx,qy,qz\n"
ROW = "tracker_pose,S1/T1,1,2,3,4,5,6,1000,20,30,,{}\n"


def test_csv_round_trip_with_quaternions(tmp_path):
    m, true, flange = _tx60_truth(1)
    c, *_ = _campaign(m, flange, "tracker_pose", 2, 2, seed=1, n_train=3, n_test=0)
    campaign_to_csv(c, tmp_path / "r.csv")
    back = campaign_from_csv(tmp_path / "r.csv", 6)
    np.testing.assert_allclose(back.quat, c.quat, rtol=0, atol=1e-15)  # renormalised
    np.testing.assert_array_equal(back.xyz, c.xyz)
    assert back.stations == ("S1", "S2") and back.targets == ("T1", "T2")


@pytest.mark.parametrize("quat,col,words", [
    ("0.5,0.5,0.5,0.6", 13, "norm"), ("1,0,0,", 16, "empty"), ("1,0,x,0", 15, "not a number")])
def test_csv_refuses_bad_quaternions(tmp_path, quat, col, words):
    with pytest.raises(CampaignError) as e:
        campaign_from_csv(_write(tmp_path, HEAD + ROW.format(quat)), 6)
    assert e.value.line == 2 and e.value.column == col and words in str(e.value)


def test_csv_quaternion_normalised_and_sign_fixed(tmp_path):
    c = campaign_from_csv(_write(tmp_path, HEAD + ROW.format("-1.0004,0,0,0")), 6)
    np.testing.assert_allclose(c.quat[0], [1, 0, 0, 0])


@pytest.mark.parametrize("rows,words", [
    ("tracker,S1,1,2,3,4,5,6,1,2,3,,,,,\n", "STATION/TARGET"),
    ("tracker,S1/T1,1,2,3,4,5,6,1,2,3,,,,,\n" + ROW.format("1,0,0,0").replace("S1/T1", "S2/T1"),
     "both tracker and tracker_pose"),
    ("tracker,S1/T1,1,2,3,4,5,6,1,2,3,,1,0,0,0\n", "tracker_pose rows")])
def test_csv_refuses_bad_tracker_rows(tmp_path, rows, words):
    with pytest.raises(CampaignError) as e:
        campaign_from_csv(_write(tmp_path, HEAD + rows), 6)
    assert words in str(e.value)


def test_analysis_measures_what_tracker_rows_cannot_see():
    from symcal.analysis.identifiability import analyze_campaign

    m, true, flange = _tx60_truth(2)
    for kind in ("tracker", "tracker_pose"):
        c, *_ = _campaign(m, flange, kind, 2, 2, seed=3, n_train=30, n_test=0)
        a = analyze_campaign(m, c)
        assert a["rank"] == a["n_parameters"] == 18
        assert a["absorbed"] == {"theta1": "station", "d1": "station",
                                 **{f"{k}{i}": "target" for i in (6, 7)
                                    for k in ("theta", "d", "a", "alpha", "beta")}}
        assert a["not_identified"] == ["theta7", "a7", "alpha7", "beta7"]
        assert "theta1, d1" in a["tool_note"] and "joint 6" in a["tool_note"]
        # the analysis' std at nominal equal the solve's to a few percent (same information)
        r = Identification(m, c).solve()
        for n, sd in a["std"].items():
            assert abs(sd / r.parameters[n]["std"] - 1) < 0.05


def test_cli_simulate_solve_analyze(tmp_path, capsys):
    from symcal.cli.main import main

    out = tmp_path
    assert main(["simulate", "--model", "tx60", "--kind", "tracker", "--stations", "2",
                 "--targets", "2", "--poses", "40", "--out", str(out / "t.csv"),
                 "--truth", str(out / "truth.json")]) == 0
    assert main(["solve", "--model", "tx60", "--data", str(out / "t.csv"), "--out",
                 str(out / "r.json"), "--quiet"]) == 0
    from symcal.fit.result import result_from_json
    r = result_from_json(out / "r.json")
    assert set(r.instruments["stations"]) == {"S1", "S2"}
    assert main(["simulate", "--model", "tx60", "--kind", "tracker", "--poses", "2",
                 "--out", str(out / "few.csv"), "--truth", str(out / "few.json")]) == 0
    assert main(["solve", "--model", "tx60", "--data", str(out / "few.csv"), "--out",
                 str(out / "few_r.json"), "--quiet"]) == 1
    assert "station 'S1'" in capsys.readouterr().err


def test_gross_errors_are_rejected_and_named():
    m, true, flange = _tx60_truth(11)
    c, train, test, truth = _campaign(m, flange, "tracker", 1, 2, seed=6)
    c = c.subset(train)
    xyz = c.xyz.copy()
    bad = [5, 40, 77]
    xyz[bad] += [[3.0, 0, 0], [0, -2.0, 0], [0, 0, 1.0]]  # a beam break, a bad reflector
    r = Identification(m, c.with_xyz(xyz)).solve()
    assert r.verdict == "calibrated", r.verdict_reason
    assert r.residuals["rejected_lines"] == sorted(int(c.line[i]) for i in bad)
    z = [(e["identified"] - true.value(n)) / e["std"] for n, e in r.parameters.items()]
    assert max(map(abs, z)) < 3.0
    from symcal.fit.options import SolveOptions
    kept_all = Identification(m, c.with_xyz(xyz)).solve(SolveOptions(reject_outliers=False))
    assert kept_all.verdict == "poor fit" and kept_all.residuals["rows_rejected"] == 0


def test_held_out_session_refits_only_the_new_station(tmp_path, capsys):
    """Train on station S1, evaluate on S2 (the tracker moved): S2's frame comes from its
    own rows by Kabsch, the robot and targets as identified; the error stays at the noise."""
    from symcal.cli.main import main
    from symcal.use.evaluate import split_campaign
    from symcal.use.tracker_eval import evaluate_tracker

    m, true, flange = _tx60_truth(11)
    c, _, _, truth = _campaign(m, flange, "tracker", 2, 2, seed=6, n_train=60, n_test=0)
    train, test = split_campaign(c, leave_out="S2")
    assert train.stations == ("S1",) and test.stations == ("S2",)
    r = Identification(m, train).solve()
    fit = evaluate_tracker(m.with_deviations(r.deviations()), r.instruments, test)
    assert fit["per_station"]["S2"]["refitted"]
    own = evaluate_tracker(true, {"targets": truth["targets"]}, test)  # S2 refitted too
    assert own["per_station"]["S2"]["refitted"]
    assert fit["rms_mm"] <= 1.10 * own["rms_mm"], (fit["rms_mm"], own["rms_mm"])
    campaign_to_csv(test, tmp_path / "s2.csv")
    r.to_json(tmp_path / "r.json")
    # the CLI judges the calibrated arm whether it is given the nominal model the result was
    # solved on (its deviations applied) or the calibrated one; another model is refused
    from symcal.kinematics.model_toml import model_to_toml as save_model

    save_model(m.with_deviations(r.deviations()), tmp_path / "cal.toml")
    for model in ("tx60", str(tmp_path / "cal.toml")):
        assert main(["evaluate", "--model", model, "--data", str(tmp_path / "s2.csv"),
                     "--result", str(tmp_path / "r.json"), "--json",
                     str(tmp_path / "e.json")]) == 0
        assert "fitted to these rows" in capsys.readouterr().out
        e = json.loads((tmp_path / "e.json").read_text())
        assert e["rms_mm"] == pytest.approx(fit["rms_mm"], rel=1e-6), model
    save_model(true, tmp_path / "other.toml")
    assert main(["evaluate", "--model", str(tmp_path / "other.toml"), "--data",
                 str(tmp_path / "s2.csv"), "--result", str(tmp_path / "r.json")]) == 2
    assert "neither the model" in capsys.readouterr().err


def test_analysis_names_an_unfixed_station():
    from symcal.analysis.identifiability import analyze_campaign

    m, true, flange = _tx60_truth(4)
    rng = np.random.default_rng(2)
    q = random_joint_angles(m, 42, rng)
    c = tracker_campaign_from_flanges(q, flange(q), place_stations(2, 2500.0, rng),
                                      target_nest(1, rng), TrackerSettings(), rng,
                                      station_of=np.r_[np.zeros(40, int), [1, 1]])
    a = analyze_campaign(m, c)
    assert len(a["frames_not_fixed"]) == 1 and "station 'S2'" in a["frames_not_fixed"][0]
    assert "not fixed: station 'S2'" in a["tool_note"]


def test_choosing_tracker_rows_beats_random_and_solves():
    """plan --choose-from on tracker candidates: the stations eliminated as nuisance, the
    targets' offsets beside the parameters; the choice beats random subsets of its size and
    its rows solve to the truth."""
    from symcal.planning.choose import choose_rows

    m, true, flange = _tx60_truth(3)
    c, *_ = _campaign(m, flange, "tracker", 2, 2, seed=4, n_train=100, n_test=0)
    ch = choose_rows(m, c, 60, "ds", random_draws=8, seed=0)
    rep = ch.report
    assert rep["kind"] == "tracker" and rep["value"] > rep["random"]["best"]
    assert set(rep["rows_per_group"]) == {"S1", "S2"} and min(rep["rows_per_group"].values()) >= 3
    r = Identification(m, ch.campaign).solve()
    assert r.verdict == "calibrated", r.verdict_reason
    z = [(e["identified"] - true.value(n)) / e["std"] for n, e in r.parameters.items()]
    assert max(map(abs, z)) < 3.0


def test_analyze_weighs_tracker_rows_by_the_instruments_sigma(tmp_path, capsys):
    """`analyze` of tracker rows: the solve's --tracker-sigma (from --result) or its own, so
    that the predicted std scales with the instrument (it said sigma 0.02 mm for a 0.1 mm
    solve: 4-5x too small); `--sigma`, which weighs camera rows, is refused there, naming
    the tracker options, and `solve --sigma` on tracker rows says it has no effect."""
    from symcal.cli.main import main

    d = tmp_path
    assert main(["simulate", "--model", "tx60", "--kind", "tracker", "--stations", "2",
                 "--targets", "2", "--poses", "30", "--seed", "1", "--out", str(d / "t.csv"),
                 "--truth", str(d / "tt.json")]) == 0
    assert main(["solve", "--model", "tx60", "--data", str(d / "t.csv"), "--out",
                 str(d / "r.json"), "--tracker-sigma", "0.1", "--sigma", "0.5",
                 "--quiet"]) in (0, 1)
    err = capsys.readouterr().err
    assert "--sigma: " in err and "no effect" in err
    assert "--tracker-sigma:" not in err and "--sigma-contact:" not in err  # typed, or apply
    rms = {}
    for tag, extra in (("default", []), ("result", ["--result", str(d / "r.json")]),
                       ("given", ["--tracker-sigma", "0.1"])):
        assert main(["analyze", "--model", "tx60", "--data", str(d / "t.csv"), "--json",
                     str(d / f"a_{tag}.json"), *extra]) == 0
        a = json.loads((d / f"a_{tag}.json").read_text())
        rms[tag] = a["tool_position_std"]["rms_mm"]
        assert a["settings"]["sigma_mm"] == (0.02 if tag == "default" else 0.1)
    # the std of a weighted least squares scales with the sigma (the ppm part stays: < 5x)
    assert 3.0 < rms["given"] / rms["default"] < 5.0, rms
    assert main(["analyze", "--model", "tx60", "--data", str(d / "t.csv"), "--sigma",
                 "0.5"]) == 2
    err = capsys.readouterr().err
    assert "--sigma: " in err and "--tracker-sigma" in err


def test_evaluate_names_an_instrument_that_moved(tmp_path, capsys):
    """Held-out rows of a station the result knows, in its frame: no warning (their error
    in the result's frame is within a few tens of percent of a frame of their own); another
    session's rows under an old station name (every Motive import is S1 by default): the
    figures are metres, and a warning names the move and the fix."""
    from symcal.cli.main import main

    d = tmp_path
    assert main(["simulate", "--model", "tx60", "--kind", "tracker", "--stations", "2",
                 "--targets", "2", "--poses", "30", "--seed", "1", "--out", str(d / "t.csv"),
                 "--truth", str(d / "tt.json")]) == 0
    assert main(["split", str(d / "t.csv"), "--out-train", str(d / "tr.csv"), "--out-test",
                 str(d / "te.csv")]) == 0
    assert main(["solve", "--model", "tx60", "--data", str(d / "tr.csv"), "--out",
                 str(d / "r.json"), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--model", "tx60", "--result", str(d / "r.json"), "--data",
                 str(d / "te.csv"), "--json", str(d / "e.json")]) == 0
    assert "moved" not in capsys.readouterr().err
    for v in json.loads((d / "e.json").read_text())["per_station"].values():
        assert v["rms_mm"] < 2 * v["own_frame_rms_mm"]
    # station S2's rows, called S1: S2 is another frame (another session)
    lines = (d / "te.csv").read_text().splitlines()
    (d / "moved.csv").write_text("\n".join(x for x in lines if ",S1/" not in x)
                                 .replace(",S2/", ",S1/") + "\n")
    assert main(["evaluate", "--model", "tx60", "--result", str(d / "r.json"), "--data",
                 str(d / "moved.csv")]) == 0
    err = capsys.readouterr().err
    assert "station S1" in err and "the instrument moved" in err and "--station" in err


def test_scalar_last_quaternions_are_named(tmp_path):
    """tracker_pose quaternions written x, y, z, w (ROS, scipy), or conjugated: the rotations
    between rows match the nominal arm's, turned by one rotation, only when read the way they
    were written, so the likely cause names the two mistakes (the rows cannot tell them
    apart); the same rows as simulated (qw first) name nothing.
    (The angle between two quaternions alone cannot tell: any permutation of the components
    keeps it.)"""
    import csv

    from symcal.cli.main import main
    from symcal.kinematics.model_toml import load_model
    from symcal.measurements.campaign_csv import campaign_from_csv
    from symcal.measurements.checks import likely_unit_mistakes

    d = tmp_path
    assert main(["simulate", "--model", "tx60", "--kind", "tracker_pose", "--poses", "40",
                 "--seed", "2", "--out", str(d / "p.csv"), "--truth", str(d / "t.json")]) == 0
    lines = (d / "p.csv").read_text().splitlines()
    rows = list(csv.reader(x for x in lines if not x.startswith("#")))
    col = {k: i for i, k in enumerate(rows[0])}
    for r in rows[1:]:
        w, x, y, z = (r[col[k]] for k in ("qw", "qx", "qy", "qz"))
        r[col["qw"]], r[col["qx"]], r[col["qy"]], r[col["qz"]] = x, y, z, w
    with open(d / "xyzw.csv", "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    model = load_model("tx60")
    assert likely_unit_mistakes(model, campaign_from_csv(d / "p.csv", n_joints=6)) == []
    hint = likely_unit_mistakes(model, campaign_from_csv(d / "xyzw.csv", n_joints=6))
    assert len(hint) == 1 and "look scalar-last (x, y, z, w) or inverted" in hint[0]
    for r in rows[1:]:  # back to qw first, conjugated: the inverse rotations
        w, x, y, z = (r[col[k]] for k in ("qx", "qy", "qz", "qw"))
        r[col["qw"]], r[col["qx"]], r[col["qy"]], r[col["qz"]] = w, f"{-float(x)!r}", \
            f"{-float(y)!r}", f"{-float(z)!r}"
    with open(d / "inv.csv", "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    hint = likely_unit_mistakes(model, campaign_from_csv(d / "inv.csv", n_joints=6))
    assert len(hint) == 1 and "look scalar-last (x, y, z, w) or inverted" in hint[0], hint
