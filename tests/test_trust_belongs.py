"""One result, one model, one campaign: a truth, a verification, a plan, a URDF and a
held-out evaluation given beside a result belong to it, or the command refuses in one line
naming both files (issue 35, rule 4)."""

import json
import os
from dataclasses import replace
from pathlib import Path

import pytest

from symcal.cli.main import main

MUKCA = Path(os.environ.get("SYMCAL_MUKCA")
             or Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca")
needs_data = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")


def _error(capsys, *names):
    """The one error line of the last command, naming every one of `names`."""
    err = [x for x in capsys.readouterr().err.splitlines() if x.startswith("symcal: error")]
    assert len(err) == 1, err
    for n in names:
        assert str(n) in err[0], (n, err[0])
    return err[0]


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    """Two TX60 campaigns of other true robots (c and o), their truths and results."""
    d = tmp_path_factory.mktemp("belong")
    for tag, seed in (("c", 1), ("o", 2)):
        assert main(["simulate", "--model", "tx60", "--out", str(d / f"{tag}.csv"), "--truth",
                     str(d / f"{tag}_t.json"), "--deviations", "random", "--seed", str(seed),
                     "--poses-per-sphere", "15"]) == 0
        assert main(["solve", "--model", "tx60", "--data", str(d / f"{tag}.csv"), "--out",
                     str(d / f"{tag}_r.json"), "--quiet"]) == 0
    return d


def test_a_truth_of_another_campaign_is_refused(two, capsys):
    d = two
    res, other = d / "c_r.json", d / "o_t.json"
    for cmd in ("verify", "errormap"):
        assert main([cmd, "--model", "tx60", "--result", str(res), "--truth", str(other)]) == 2
        line = _error(capsys, res, other, d / "c.csv")
        assert "is not the truth of" in line
    # its own truth: the record matches the solve's fingerprint and file hash
    t = json.loads((d / "c_t.json").read_text())["campaign"]
    r = json.loads(res.read_text())
    assert t["fingerprint"] == r["solver"]["solved_on"]["campaign_sha256"]
    assert t["sha256"] == r["provenance"]["files"]["data"]["sha256"]
    assert main(["verify", "--model", "tx60", "--result", str(res), "--truth",
                 str(d / "c_t.json"), "--json", str(d / "v.json")]) == 0
    assert main(["errormap", "--model", "tx60", "--result", str(res), "--truth",
                 str(d / "c_t.json")]) == 0
    # an older truth, without the record: no check possible, accepted
    old = json.loads(other.read_text())
    del old["campaign"]
    (d / "old_t.json").write_text(json.dumps(old))
    assert main(["errormap", "--model", "tx60", "--result", str(res), "--truth",
                 str(d / "old_t.json")]) == 0


def test_a_truth_of_another_campaign_is_refused_beside_a_calibrated_model(two, capsys):
    """`errormap --calibrated CAL.toml --truth T`: CAL's first line names its campaign and
    result (solve --model-out), so another simulation's truth is refused as with --result
    (it was accepted: 1.68 mm 'against the truth'); with the result gone, by the campaign's
    name; its own truth passes."""
    d = two
    assert main(["solve", "--model", "tx60", "--data", str(d / "c.csv"), "--out",
                 str(d / "c_r2.json"), "--model-out", str(d / "c_cal.toml"), "--quiet"]) == 0
    capsys.readouterr()
    args = ["errormap", "--model", "tx60", "--calibrated", str(d / "c_cal.toml"), "--truth"]
    assert main([*args, str(d / "o_t.json")]) == 2
    assert "is not the truth of" in _error(capsys, d / "o_t.json", d / "c_cal.toml")
    assert main([*args, str(d / "c_t.json")]) == 0
    (d / "c_r2.json").unlink()
    assert main([*args, str(d / "o_t.json")]) == 2
    assert "calibrated from" in _error(capsys, d / "o_t.json", d / "c.csv")


def test_report_refuses_a_verification_of_another_result(two, capsys):
    d = two
    for tag in ("c", "o"):
        assert main(["verify", "--model", "tx60", "--result", str(d / f"{tag}_r.json"),
                     "--truth", str(d / f"{tag}_t.json"), "--moves", "10", "--n-poses", "3",
                     "--json", str(d / f"v_{tag}.json")]) == 0
    v = json.loads((d / "v_o.json").read_text())
    assert v["result"]["path"] == str(d / "o_r.json")
    capsys.readouterr()
    out = d / "x.html"
    assert main(["report", "--result", str(d / "c_r.json"), "--verify", str(d / "v_o.json"),
                 "--out", str(out)]) == 2
    assert "verified another result" in _error(capsys, d / "c_r.json", d / "v_o.json")
    assert not out.exists()
    assert main(["report", "--result", str(d / "c_r.json"), "--verify", str(d / "v_c.json"),
                 "--out", str(out)]) == 0 and out.exists()


def test_a_plan_of_another_robot_or_kind_is_refused(two):
    from symcal.cli._belongs import check_plan, plan_record
    from symcal.errors import InputError
    from symcal.fit.result import result_from_json
    from symcal.kinematics.model_toml import load_model

    r = result_from_json(two / "c_r.json")
    tx60 = load_model("tx60")
    check_plan({"made_for": plan_record(tx60, "camera")}, r, "r.json", "p.json")
    check_plan({"criterion": "ds"}, r, "r.json", "p.json")  # an older plan report: passes
    with pytest.raises(InputError, match=r"p.json is a plan for .* r.json.*a contact plan"):
        check_plan({"made_for": plan_record(tx60, "contact")}, r, "r.json", "p.json")
    panda = {"model": "panda (panda_link0 -> ball_link)", "n_joints": 7,
             "parameters": ["a1"], "kind": "camera"}
    with pytest.raises(InputError, match="it plans 'panda"):
        check_plan({"made_for": panda}, r, "r.json", "p.json")
    renamed = {**plan_record(tx60, "camera"), "n_joints": 7}
    with pytest.raises(InputError, match="7 joints, the result's model 6"):
        check_plan({"made_for": renamed}, r, "r.json", "p.json")


def test_a_measured_plan_of_another_result_is_refused(two, capsys):
    d = two
    plan = d / "moves.csv"
    assert main(["verify", "--model", "tx60", "--result", str(d / "c_r.json"), "--plan-moves",
                 str(plan), "--moves", "5", "--n-poses", "2"]) == 0
    assert "# result sha256 " in plan.read_text()
    capsys.readouterr()
    assert main(["verify", "--model", "tx60", "--result", str(d / "o_r.json"), "--measured",
                 str(plan)]) == 2
    assert "plan of another result" in _error(capsys, plan, d / "o_r.json")
    # its own result passes the check (and stops at the readings not filled in)
    assert main(["verify", "--model", "tx60", "--result", str(d / "c_r.json"), "--measured",
                 str(plan)]) == 2
    assert "fill in the reading" in _error(capsys, plan)


def test_simulate_from_a_plan_refuses_what_the_plan_decides(two, capsys):
    d = two
    for extra, flag in ((["--spheres", "7"], "--spheres"), (["--kind", "camera"], "--kind")):
        assert main(["simulate", "--model", "tx60", "--from-plan", str(d / "c.csv"), *extra,
                     "--out", str(d / "p.csv"), "--truth", str(d / "p_t.json")]) == 2
        assert "the plan decides" in _error(capsys, "--from-plan", d / "c.csv", flag)
        assert not (d / "p.csv").exists()
    assert main(["simulate", "--model", "tx60", "--from-plan", str(d / "c.csv"),
                 "--out", str(d / "p.csv"), "--truth", str(d / "p_t.json")]) == 0


def test_evaluate_applies_the_result_on_contact_rows(tmp_path, capsys):
    """``evaluate --model NOMINAL --result R`` judges R's calibration: the same figures as
    its calibrated model (``solve --model-out``), not the nominal's."""
    d = tmp_path
    assert main(["simulate", "--model", "tx60", "--kind", "contact", "--out",
                 str(d / "train.csv"), "--truth", str(d / "train_t.json"), "--deviations",
                 "random", "--seed", "3", "--poses-per-sphere", "25", "--sigma", "0.02"]) == 0
    # the test rows: the same true robot (seed 3), other configurations (--seed)
    assert main(["simulate", "--model", "tx60", "--kind", "contact", "--out",
                 str(d / "test.csv"), "--truth", str(d / "test_t.json"), "--deviations",
                 str(d / "train_t.json"), "--seed", "4", "--poses-per-sphere", "25",
                 "--sigma", "0.02"]) == 0
    # the built-in TX60's tool frame: its two tilts are not seen by a ball (exit 1, forced)
    assert main(["solve", "--model", "tx60", "--data", str(d / "train.csv"), "--out",
                 str(d / "r.json"), "--model-out", str(d / "cal.toml"), "--quiet",
                 "--force"]) == 1
    figures = {}
    for tag, args in (("nominal", ["--model", "tx60"]),
                      ("result", ["--model", "tx60", "--result", str(d / "r.json")]),
                      ("cal", ["--model", str(d / "cal.toml")]),
                      ("cal+result", ["--model", str(d / "cal.toml"), "--result",
                                      str(d / "r.json")])):
        assert main(["evaluate", *args, "--data", str(d / "test.csv"), "--json",
                     str(d / f"e_{tag}.json")]) == 0
        figures[tag] = json.loads((d / f"e_{tag}.json").read_text())["consistency_rms_mm"]
    assert figures["result"] == pytest.approx(figures["cal"], rel=1e-9)
    assert figures["cal+result"] == pytest.approx(figures["cal"], rel=1e-9)
    assert figures["result"] < 0.5 * figures["nominal"], figures
    capsys.readouterr()
    # held-out, or not: the test rows are; the training rows, and a file holding them, not
    e = json.loads((d / "e_result.json").read_text())
    assert e["held_out"] is True and e["rows_solved_on"] == 0
    lines = (d / "train.csv").read_text().splitlines()
    body = [x for x in lines if x and not x.startswith("#")]
    tests = [x for x in (d / "test.csv").read_text().splitlines()
             if x and not x.startswith("#")][1:]
    (d / "both.csv").write_text("\n".join(body + tests) + "\n")
    n_train = sum(1 for x in body[1:] if not x.startswith("spacing"))
    for name, solved_on in (("train.csv", n_train), ("both.csv", n_train)):
        assert main(["evaluate", "--model", "tx60", "--result", str(d / "r.json"), "--data",
                     str(d / name), "--json", str(d / "e_in.json")]) == 0
        out = capsys.readouterr()
        assert f"{solved_on} of the" in out.err and "not held-out" in out.err
        e = json.loads((d / "e_in.json").read_text())
        assert e["held_out"] is False and e["rows_solved_on"] == solved_on
    # the calibrated model alone (no --result): its first line names the result it came from
    assert main(["evaluate", "--model", str(d / "cal.toml"), "--data", str(d / "train.csv"),
                 "--json", str(d / "e_cal_in.json")]) == 0
    assert "not held-out" in capsys.readouterr().err
    assert json.loads((d / "e_cal_in.json").read_text())["rows_solved_on"] == n_train
    assert json.loads((d / "e_cal.json").read_text())["held_out"] is True
    # the report names it for what it is
    assert main(["report", "--result", str(d / "r.json"), "--evaluate", str(d / "e_in.json"),
                 "--out", str(d / "rep.html")]) == 0
    page = (d / "rep.html").read_text()
    assert "In-sample evaluation, not held-out" in page and "Held-out evaluation" not in page


@needs_data
def test_urdf_export_refuses_a_urdf_the_model_was_not_imported_from(tmp_path, capsys):
    from symcal.analysis.selection import select_identified
    from symcal.cli._belongs import check_urdf_of
    from symcal.errors import InputError
    from symcal.kinematics.model_toml import model_to_toml
    from symcal.robots.urdf import model_from_urdf

    plain, bota = MUKCA / "urdf" / "panda.urdf", MUKCA / "urdf" / "panda_plus_bota.urdf"
    nominal = select_identified(model_from_urdf(plain, "ball_link")[0])[0]
    other = model_from_urdf(bota, "ball_link")[0]
    cal = nominal.with_deviations({"a2": 0.3, "theta3": -0.1})
    cal = replace(cal, name=cal.name + " (calibrated)")
    check_urdf_of(cal, nominal, "cal.toml", "panda.urdf")
    with pytest.raises(InputError, match=r"imported from 'panda', not 'panda_plus_bota'"):
        check_urdf_of(cal, other, "cal.toml", "bota.urdf")
    # named otherwise (urdf import --name): the tool offset the calibration held, 38 mm off
    with pytest.raises(InputError, match=r"d7, which the calibration holds at its nominal, is "
                                         r"240\.528 mm there and 278\.528"):
        check_urdf_of(replace(cal, name="my arm"), other, "cal.toml", "bota.urdf")
    model_to_toml(cal, tmp_path / "cal.toml")
    out = tmp_path / "x.urdf"
    assert main(["urdf", "export", "--model", str(tmp_path / "cal.toml"), "--urdf", str(bota),
                 "--out", str(out)]) == 2
    _error(capsys, tmp_path / "cal.toml", bota)
    assert not out.exists()
    assert main(["urdf", "export", "--model", str(tmp_path / "cal.toml"), "--urdf", str(plain),
                 "--out", str(out)]) == 0 and out.exists()


def test_a_tracker_evaluation_goes_into_the_report(tmp_path, capsys):
    """`evaluate --json` of tracker rows (a station left out) is one `report --evaluate`
    takes (it was refused as 'not a symcal evaluate JSON'), shown with its RMS; the same
    evaluation on the training station is in-sample."""
    d = tmp_path
    assert main(["simulate", "--model", "tx60", "--kind", "tracker", "--stations", "2",
                 "--targets", "2", "--poses", "30", "--seed", "1", "--out", str(d / "t.csv"),
                 "--truth", str(d / "tt.json")]) == 0
    assert main(["split", str(d / "t.csv"), "--leave-out", "S2", "--out-train",
                 str(d / "s1.csv"), "--out-test", str(d / "s2.csv")]) == 0
    assert main(["solve", "--model", "tx60", "--data", str(d / "s1.csv"), "--out",
                 str(d / "r.json"), "--quiet"]) == 0
    for name, held in (("s2", True), ("s1", False)):
        assert main(["evaluate", "--model", "tx60", "--result", str(d / "r.json"), "--data",
                     str(d / f"{name}.csv"), "--json", str(d / f"e_{name}.json")]) == 0
        assert json.loads((d / f"e_{name}.json").read_text())["held_out"] is held
    e = json.loads((d / "e_s2.json").read_text())
    assert main(["report", "--result", str(d / "r.json"), "--evaluate", str(d / "e_s2.json"),
                 "--out", str(d / "rep.html")]) == 0
    page = (d / "rep.html").read_text()
    assert f"Held-out evaluation (e_s2.json, {e['rows']} rows)" in page
    assert f"{e['rms_mm']:.4g}"[:5] in page
