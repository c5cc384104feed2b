"""Trust, part 3 (issue 35): too perfect is not calibrated, results that belong to their
inputs, table entries the data determine, joint-error results in every command, groups."""

import json

import numpy as np
import pytest

from symcal.cli.main import main

PHYSICAL_FLOOR_MM = 1e-4  # symcal.fit.verdict's: checked in the first test


def test_the_floor_judges_every_measured_kind():
    from symcal.fit import verdict
    from symcal.fit.verdict import not_measured

    assert verdict.PHYSICAL_FLOOR_MM == PHYSICAL_FLOOR_MM
    assert not_measured({"point": 1e-12, "distance": 3e-12, "contact": None})
    assert not_measured({"point": 1e-12, "distance": 2 * PHYSICAL_FLOOR_MM}) is None
    assert not_measured({"point": None}) is None and not_measured(None) is None


def test_a_plan_that_was_never_measured_is_not_measured(tmp_path, capsys):
    """A plan's placeholders (x, y = 0, z = the stand-off: what a perfectly centred camera sees
    on the nominal robot) solve to the nominal model: verdict 'not measured', exit 1, no model
    written (not even with --force)."""
    from symcal.kinematics.model_toml import load_model
    from symcal.measurements.campaign_csv import campaign_to_csv
    from symcal.sim.simulate import SimulationSettings, simulate_campaign

    plan, out, cal = tmp_path / "plan.csv", tmp_path / "r.json", tmp_path / "cal.toml"
    c, _ = simulate_campaign(load_model("tx60"), {}, SimulationSettings(
        poses_per_sphere=10, n_pairs=4, sigma=0.0, sigma_z=0.0, seed=2))
    assert np.abs(c.xyz[:, :2]).max() < 1e-9  # the plan's placeholders exactly
    campaign_to_csv(c, plan)
    capsys.readouterr()
    rc = main(["solve", "--model", "tx60", "--data", str(plan), "--out", str(out),
               "--model-out", str(cal), "--force", "--quiet"])
    r = json.loads(out.read_text())
    err = capsys.readouterr().err
    assert rc == 1 and r["verdict"] == "not measured", r["verdict_reason"]
    assert "not measurements" in r["verdict_reason"] and not cal.exists()
    assert "estimated from the data" not in r["verdict_reason"] + err
    # plan refuses it too, without advising a --force that plan does not have
    assert main(["plan", "--model", "tx60", "--out", str(tmp_path / "p.csv"), "--result",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert "not a calibration" in err and "--force" not in err



@pytest.mark.parametrize("kind", ["tracker", "tracker_pose"])
def test_a_noise_free_tracker_campaign_is_not_measured(tmp_path, capsys, kind):
    """Tracker rows computed from a model (no noise): 'not measured', exit 1; the tracker
    RMS is judged with the other kinds' (it was not, and such a solve said 'calibrated')."""
    data, out = tmp_path / "t.csv", tmp_path / "r.json"
    extra = ["--sigma-angle", "0"] if kind == "tracker_pose" else []
    assert main(["simulate", "--model", "tx60", "--kind", kind, "--sigma", "0", "--ppm", "0",
                 *extra, "--out", str(data), "--truth", str(tmp_path / "truth.json")]) == 0
    capsys.readouterr()
    rc = main(["solve", "--model", "tx60", "--data", str(data), "--out", str(out), "--quiet"])
    r = json.loads(out.read_text())
    assert rc == 1 and r["verdict"] == "not measured", r["verdict_reason"]
    assert r["residuals"]["tracker_rms_mm"] < 1e-6 and "tracker" in r["verdict_reason"]


import os
from pathlib import Path

MUKCA = Path(os.environ.get("SYMCAL_MUKCA")
             or Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca")
needs_data = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")


@pytest.fixture(scope="module")
def panda():
    from symcal.analysis.selection import select_identified
    from symcal.robots.urdf import model_from_urdf

    model, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    return select_identified(model)[0]


@needs_data
def test_a_contact_campaign_of_the_nominal_is_not_measured(panda):
    """Contact rows computed from the nominal robot (a contact plan, a copied nominal): 'not
    measured', and no contact sigma is said to be estimated from residuals of 0."""
    from symcal.analysis.selection import synthetic_contact_campaign
    from symcal.fit.identify import Identification

    c = synthetic_contact_campaign(panda, n_positions=3, rows=20, seed=1)
    r = Identification(panda, c).solve()
    assert r.success and r.verdict == "not measured", r.verdict_reason
    assert r.residuals["contact_rms_mm"] < PHYSICAL_FLOOR_MM
    assert not r.solver["sigma_contact_estimated"]
    assert "estimated from the data" not in r.verdict_reason


def test_an_offset_the_tool_does_not_see_is_not_recommended():
    """A tool point on joint 6's axis (a ball on the flange): a joint-6 zero offset barely moves
    it, so the offsets-alone fit of a calibration that moved the tool 1 mm sideways is not
    determined there (today's fit recommends tens of degrees); the determined offsets keep
    their value and std against an independent least squares (scipy)."""
    from dataclasses import replace

    from scipy.optimize import least_squares

    from symcal.kinematics.chain import Chain
    from symcal.kinematics.model_toml import load_model
    from symcal.use.compensate import joint_offsets_only

    tx = load_model("tx60")
    nominal = tx.nominal.copy()
    nominal[6] = [0.0, 0.0, 0.02, 0.0, 0.0]  # the tool point 20 um off joint 6's axis
    ball = replace(tx, nominal=nominal)
    cal = ball.with_deviations({"a7": 1.0, "theta2": 0.05, "theta3": -0.03, "a2": 0.2})
    off = joint_offsets_only(ball, cal, n_poses=400)
    assert "theta6" in off["undetermined"] and off["offsets_deg"]["theta6"] == 0.0
    assert off["std_deg"]["theta6"] * 2 > ball.default_bounds[1]  # known worse than +-2 deg
    assert {"theta2", "theta3"}.isdisjoint(off["undetermined"])
    # the determined offsets: scipy's least squares over the same poses, theta6 held at 0
    rng = np.random.default_rng(0)
    q = rng.uniform(ball.limits[:, 0], ball.limits[:, 1], (400, 6))
    chain = Chain(ball)
    target = chain.tool_pose(q, cal.nominal_vector())[:, :3, 3]
    keep = [n for n in off["offsets_deg"] if n not in off["undetermined"]]
    idx = [ball.index(n) for n in keep]

    def err(d):
        p = ball.nominal_vector()
        p[idx] += d
        return (chain.tool_pose(q, p)[:, :3, 3] - target).ravel()

    ref = least_squares(err, np.zeros(len(idx)), method="lm").x
    got = np.array([off["offsets_deg"][n] for n in keep])
    np.testing.assert_allclose(got, ref, atol=1e-6)


@pytest.fixture(scope="module")
def with_terms_result(tmp_path_factory):
    """A TX60 result with harmonic joint-error terms (h1), its campaign and another campaign."""
    from symcal.analysis.nongeometric import Terms, with_terms
    from symcal.fit.identify import Identification
    from symcal.kinematics.model_toml import load_model
    from symcal.measurements.campaign_csv import campaign_to_csv
    from symcal.sim.simulate import SimulationSettings, simulate_campaign

    d = tmp_path_factory.mktemp("terms")
    m = load_model("tx60")
    c, _ = simulate_campaign(m, None, SimulationSettings(seed=4, poses_per_sphere=25))
    other, _ = simulate_campaign(m, None, SimulationSettings(seed=5, poses_per_sphere=25))
    campaign_to_csv(c, d / "c.csv")
    campaign_to_csv(other, d / "other.csv")
    r = Identification(with_terms(m, Terms(1)), c, compiled=False).solve()
    r.to_json(d / "r.json")
    return d, r


@pytest.fixture
def no_compile(monkeypatch):
    """The row functions on CasADi's virtual machine: no C compile of a new model in a test."""
    import symcal.fit.identify as identify
    from symcal.fit.rowfuns import row_functions

    monkeypatch.setattr(identify, "row_functions",
                        lambda chain, x, compiled=True, kinds=None: row_functions(
                            chain, x, False, *(() if kinds is None else (kinds,))))


def test_a_result_with_joint_error_terms_works_in_every_command(with_terms_result, no_compile,
                                                               capsys):
    d, r = with_terms_result
    from symcal.kinematics.model import is_term

    terms = [n for n in r.parameters if is_term(n)]
    assert terms and r.solver["solved_on"]["terms"] == terms
    res = str(d / "r.json")
    assert main(["report", "--result", res, "--model", "tx60", "--data", str(d / "c.csv"),
                 "--out", str(d / "rep.html")]) == 0
    assert main(["errormap", "--model", "tx60", "--result", res, "--uncertainty",
                 "--json", str(d / "map.json")]) == 0
    assert json.loads((d / "map.json").read_text())["summary"]["std_mean_mm"] > 0
    capsys.readouterr()
    assert main(["compensate", "--model", "tx60", "--result", res, "--table"]) == 0
    assert "h1s1" in capsys.readouterr().out
    assert main(["analyze", "--model", "tx60", "--data", str(d / "c.csv"), "--result", res,
                 "--json", str(d / "a.json")]) == 0
    a = json.loads((d / "a.json").read_text())
    assert a["n_parameters"] == len(r.parameters) == 22 + len(terms)  # no term dropped


def test_a_result_beside_another_campaign_or_model_is_refused(with_terms_result, capsys):
    d, r = with_terms_result
    res = str(d / "r.json")
    assert main(["report", "--result", res, "--model", "tx60", "--data", str(d / "other.csv"),
                 "--out", str(d / "bad.html")]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.startswith("symcal: error")]
    assert len(err) == 1 and res in err[0] and "other.csv" in err[0] and "campaign" in err[0]
    assert not (d / "bad.html").exists()
    data = json.loads((d / "r.json").read_text())
    data["solver"]["solved_on"].update(model="panda", n_joints=7)
    data["model"] = "panda"
    (d / "panda.json").write_text(json.dumps(data))
    assert main(["compensate", "--model", "tx60", "--result", str(d / "panda.json"),
                 "--table"]) == 2
    err = capsys.readouterr().err
    assert "'panda' (7 joints), not on tx60" in err and "6 joints" in err


def test_an_evaluation_of_another_fit_is_refused(with_terms_result):
    from symcal.errors import InputError
    from symcal.fit.belongs import calibration_record, check_evaluation, model_of_result
    from symcal.kinematics.model_toml import load_model

    d, r = with_terms_result
    m = model_of_result(r, load_model("tx60"), "r.json", "tx60")
    mine = calibration_record(m.with_deviations(r.deviations()), "cal.toml")
    check_evaluation(r, {"calibration": mine}, "r.json", "e.json")
    other = m.with_deviations({**r.deviations(), "a2": r.deviations()["a2"] + 0.01})
    with pytest.raises(InputError, match="e.json judged another calibration than r.json"):
        check_evaluation(r, {"calibration": calibration_record(other, "x.toml")}, "r.json",
                         "e.json")
    with pytest.raises(InputError, match="does not say which model"):
        check_evaluation(r, {"consistency_rms_mm": 0.1}, "r.json", "e.json")


@needs_data
def test_a_plate_position_with_another_tool_is_left_out_and_named(panda):
    """Position P2 measured with another ball (3 mm off in the tool frame): its two sockets
    scatter far more than the others, so the position is named and left out; the clean
    campaign leaves every group in."""
    from symcal.analysis.selection import synthetic_contact_campaign
    from symcal.fit.identify import Identification

    c = synthetic_contact_campaign(panda, n_positions=5, rows=20, seed=2, sigma=0.05)
    clean = Identification(panda, c).solve()
    assert "rejected_groups" not in clean.residuals
    xyz = np.array(c.xyz)
    xyz[np.char.startswith(c.group.astype(str), "P2/")] = [3.0, 0.0, 0.0]
    r = Identification(panda, c.with_xyz(xyz)).solve()
    bad = r.residuals["rejected_groups"]
    assert [e["name"] for e in bad] == ["P2"] and bad[0]["groups"] == ["P2/0", "P2/1"]
    assert "P2/0" not in r.spheres and "position 'P2'" in r.warnings[0]
    assert r.residuals["rows_rejected"] >= bad[0]["rows"]


@needs_data
def test_raw_panda_2_names_the_authors_faulty_position(tmp_path, capsys):
    """MUKCa's raw panda_2 holds the position its authors removed (panda_2_clean lacks 'high');
    the default solve names it and leaves it out."""
    csv, res = tmp_path / "p2.csv", tmp_path / "r.json"
    assert main(["urdf", "import", str(MUKCA / "urdf" / "panda.urdf"), "--tip", "ball_link",
                 "--out", str(tmp_path / "panda.toml")]) == 0
    assert main(["import", "mukca", str(MUKCA / "data" / "panda_2"), "--spacing", "50",
                 "--out", str(csv)]) == 0
    capsys.readouterr()
    main(["solve", "--model", str(tmp_path / "panda.toml"), "--data", str(csv), "--out",
          str(res)])
    out = capsys.readouterr().out
    r = json.loads(res.read_text())
    clean = {p.name for p in (MUKCA / "data" / "panda_2_clean").iterdir() if p.is_dir()}
    raw = {p.name for p in (MUKCA / "data" / "panda_2").iterdir() if p.is_dir()}
    assert [e["name"] for e in r["residuals"]["rejected_groups"]] == sorted(raw - clean)
    assert "left out as a whole: high" in out
    assert main(["report", "--result", str(res), "--model", str(tmp_path / "panda.toml"),
                 "--data", str(csv), "--out", str(tmp_path / "r.html")]) == 0
    assert "Left out as wrong as a whole" in (tmp_path / "r.html").read_text()
    # analyze at that result takes the campaign the solve used, without the position
    assert main(["analyze", "--model", str(tmp_path / "panda.toml"), "--data", str(csv),
                 "--result", str(res)]) == 0


def test_the_example_images_carry_the_cells_scatter():
    """The campaign the example sphere images show solves at the default sigma with a sigma
    factor near 1: no 'residuals 100x smaller than the stated sigma' warning in README's
    walk-through (the images were noise-free: factor about 0.01)."""
    from symcal.fit.identify import Identification
    from symcal.kinematics.model_toml import load_model
    from symcal.sim.examples import example_campaign

    r = Identification(load_model("tx60"), example_campaign()).solve()
    assert r.verdict == "calibrated" and 0.5 < r.analysis["sigma_posterior"] < 2.0
    assert "smaller than the stated sigma" not in r.verdict_reason


def test_handeye_on_a_result_with_joint_error_terms(tmp_path, monkeypatch, capsys):
    """`camera handeye --result` of a `--nongeometric h1` solve: the flange of the arm with
    its terms (it was a CasADi shape traceback), the same mount as `--model` of the solve's
    calibrated model (which carries the terms), to 1e-6 (mm, deg), with stds no smaller
    (the result's covariance is propagated into the mount's)."""
    from pathlib import Path

    monkeypatch.chdir(tmp_path)
    assert main(["example-cell", "--out", "."]) == 0
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:25", "--out", "cam.yaml",
                 *sorted(str(p) for p in Path("board").glob("*.png"))]) == 0
    assert main(["simulate", "--model", "tx60", "--out", "c.csv", "--truth", "t.json",
                 "--seed", "0"]) == 0
    assert main(["solve", "--model", "tx60", "--data", "c.csv", "--out", "h1.json",
                 "--model-out", "h1.toml", "--nongeometric", "h1", "--quiet"]) == 0
    views = sorted(str(p) for p in Path("handeye").glob("*.png"))
    common = ["--camera", "cam.yaml", "--board", "chessboard:9x6:25",
              "--joints", "handeye_joints.csv", *views]
    assert main(["camera", "handeye", "--model", "tx60", "--result", "h1.json",
                 "--out", "a.json", *common]) in (0, 1)
    assert main(["camera", "handeye", "--model", "h1.toml", "--out", "b.json", *common]) in (0, 1)
    assert "Traceback" not in capsys.readouterr().err
    a, b = (json.loads(Path(f).read_text())["tool"] for f in ("a.json", "b.json"))
    for k in ("a6", "theta7", "d7", "a7", "alpha7", "beta7"):
        assert abs(a[k] - b[k]) < 1e-6, (k, a[k], b[k])
        assert a["std"][k] >= b["std"][k]  # --result: the arm's own uncertainty inherited
