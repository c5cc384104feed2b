"""symcal compensate and errormap: commanded with compensation, executed on the truth."""

import json

import numpy as np
import pytest

from symcal.kinematics.chain import Chain
from symcal.cli.main import main
from symcal.use.compensate import (CONVENTIONS, Targets, angles_from_rotation, compensate,
                               joint_offsets_only, rotation_from_angles, targets_from_csv)
from symcal.errors import CampaignError
from symcal.kinematics.ik import IK
from symcal.kinematics.frames import camera_frames_looking_at


@pytest.fixture(scope="module")
def setting(model, noisy_campaign, noisy_result):
    truth = model.with_deviations(noisy_campaign[1].deviations)
    cal = model.with_deviations(noisy_result.deviations())
    rng = np.random.default_rng(0)
    n = 1000
    P = rng.uniform([300, -250, -250], [500, 250, 0], (n, 3))
    T = camera_frames_looking_at(P, np.zeros(n), rng.uniform(0, 20, n), rng.uniform(0, 360, n),
                                 rng.uniform(-90, 90, n))
    return truth, cal, Targets(T, np.full((n, 6), np.nan), np.arange(2, n + 2), "rpy", "mem")


def _executed_error(model, truth, out, T):
    ok = [r for r in out["rows"] if r["ok"]]
    q = np.array([r["q"] for r in ok])
    idx = np.array([r["line"] - 2 for r in ok])
    P = Chain(model).tool_pose(q, truth.nominal_vector())[:, :3, 3]
    return np.linalg.norm(P - T[idx, :3, 3], axis=1), len(ok)


def test_compensation_on_the_truth(model, setting):
    truth, cal, targets = setting
    home = (0, 30, 100, 0, 50, 0)
    e_comp, n_ok = _executed_error(model, truth, compensate(model, cal, targets, q_ref=home),
                                   targets.T)
    e_nom, _ = _executed_error(model, truth, compensate(model, model, targets, q_ref=home),
                               targets.T)
    assert n_ok >= 950
    assert e_comp.mean() <= 0.03 and e_nom.mean() > 0.5


def test_cartesian_mode_gives_the_same_joints_through_the_nominal_ik(model, setting):
    _, cal, targets = setting
    home = (0, 30, 100, 0, 50, 0)
    j = compensate(model, cal, targets, "joints", q_ref=home)
    c = compensate(model, cal, targets, "cartesian", q_ref=home)
    ok = [r for r in c["rows"] if r["ok"]]
    T_out = np.array([r["T_out"] for r in ok])
    res = IK(Chain(model)).solve(T_out, model.nominal_vector())
    qj = np.array([r["q"] for r in j["rows"] if r["ok"]])
    diff = np.where(res.ok, np.abs(res.q - qj[:, None, :]).max(axis=2), np.inf).min(axis=1)
    assert diff.max() <= 1e-6


def test_joint_offsets_alone_leave_an_error(model, setting):
    _, cal, _ = setting
    off = joint_offsets_only(model, cal, n_poses=500)
    assert 0 < off["offsets_mean_mm"] < off["nominal_mean_mm"]
    assert set(off["offsets_deg"]) == {f"theta{i}" for i in range(1, 7)}


@pytest.mark.parametrize("convention", list(CONVENTIONS))
def test_angle_conventions_round_trip(convention):
    rng = np.random.default_rng(1)
    for _ in range(50):
        v = rng.normal(size=4) if convention == "abb" else rng.uniform(-170, 170, 3) * [1, 0.5, 1]
        R = rotation_from_angles(v, convention)
        R2 = rotation_from_angles(angles_from_rotation(R, convention), convention)
        assert np.allclose(R, R2, atol=1e-12) and np.allclose(R @ R.T, np.eye(3), atol=1e-12)


def _write_targets(path, T, convention="rpy"):
    cols = ["x", "y", "z", *CONVENTIONS[convention][0]]
    lines = [",".join(cols)]
    for t in T:
        lines.append(",".join(repr(float(v)) for v in
                              [*t[:3, 3], *angles_from_rotation(t[:3, :3], convention)]))
    path.write_text("\n".join(lines) + "\n")


def test_cli_compensate_and_bad_input(tmp_path, capsys, setting, model, noisy_result):
    truth, cal, targets = setting
    res = tmp_path / "r.json"
    noisy_result.to_json(res)
    tg = tmp_path / "t.csv"
    _write_targets(tg, targets.T[:20], "kuka")
    out = tmp_path / "c.csv"
    assert main(["compensate", "--model", "tx60", "--result", str(res), "--targets", str(tg),
                 "--angles", "kuka", "--out", str(out), "--reference", "0,30,100,0,50,0"]) == 0
    text = out.read_text()
    assert "# angles: kuka" in text and "line,branch,ok,reason,error_mm,error_deg,std_mm,q1" in text
    # each row carries the predicted std of the tool position from the result's covariance
    rows = [l.split(",") for l in text.splitlines() if l and l[0].isdigit()]
    assert rows and all(0.001 < float(r[6]) < 0.2 for r in rows if r[2] == "1")
    # a malformed targets file names file, line and column
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z,a,b,c\n1,2,3,4,5,6\n1,2,x,4,5,6\n")
    with pytest.raises(CampaignError, match=r"bad.csv, line 3, column 3: z: 'x' is not a number"):
        targets_from_csv(bad, "kuka")
    assert main(["compensate", "--model", "tx60", "--result", str(res), "--targets", str(bad),
                 "--out", str(out)]) == 2
    assert "expected the header to start with x,y,z,rx,ry,rz" in capsys.readouterr().err
    # a result that did not converge is refused unless --force
    data = json.loads(res.read_text())
    data.update(success=False, status="Maximum_Iterations_Exceeded", verdict="not converged")
    res.write_text(json.dumps(data))
    assert main(["compensate", "--model", "tx60", "--result", str(res), "--targets", str(tg),
                 "--angles", "kuka", "--out", str(tmp_path / "c2.csv")]) == 2
    assert "not a calibration (--force" in capsys.readouterr().err
    assert not (tmp_path / "c2.csv").exists()
    assert main(["compensate", "--model", "tx60", "--result", str(res), "--targets", str(tg),
                 "--angles", "kuka", "--out", str(tmp_path / "c2.csv"), "--force"]) == 0
    assert "# FORCED" in (tmp_path / "c2.csv").read_text()


def test_calibrated_model_that_does_not_match(tmp_path, capsys, model):
    from symcal.kinematics.model_toml import model_to_toml
    other = model.with_deviations({"d4": 80.0})
    model_to_toml(other, tmp_path / "o.toml")
    assert main(["compensate", "--model", "tx60", "--calibrated", str(tmp_path / "o.toml"),
                 "--table"]) == 2
    assert "not a calibration of this model" in capsys.readouterr().err


def test_unreachable_targets_are_flagged(tmp_path, capsys, model, noisy_result):
    res = tmp_path / "r.json"
    noisy_result.to_json(res)
    tg = tmp_path / "t.csv"
    tg.write_text("x,y,z,rx,ry,rz\n400,0,-100,180,0,0\n5000,0,0,180,0,0\n")
    out = tmp_path / "c.csv"
    assert main(["compensate", "--model", "tx60", "--result", str(res), "--targets", str(tg),
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "1 of 2 targets not reached (lines 3" in err[0]
    assert "out of reach by" in err[0]
    # 5000 mm from the base, beyond the TX60's reach of about 700 mm from its shoulder
    gap = float(err[0].split("out of reach by ")[1].split(" mm")[0])
    assert 4000 < gap < 4700, gap
    rows = out.read_text().splitlines()
    assert rows[-1].startswith("3,,0,out of reach by") and rows[-2].split(",")[2] == "1"


def test_errormap(tmp_path, model, noisy_campaign, noisy_result):
    from symcal.use.errormap import error_map
    truth = model.with_deviations(noisy_campaign[1].deviations)
    cal = model.with_deviations(noisy_result.deviations())
    m = error_map(model, cal, truth, n_poses=4000, n_grid=10)
    s = m["summary"]
    # independent check of the nominal error on the same seed's configurations
    rng = np.random.default_rng(0)
    q = rng.uniform(model.limits[:, 0], model.limits[:, 1], (4000, 6))
    ch = Chain(model)
    e = np.linalg.norm(ch.tool_pose(q, cal.nominal_vector())[:, :3, 3] - ch.tool_pose(q)[:, :3, 3],
                       axis=1)
    assert s["nominal_mean_mm"] == pytest.approx(e.mean(), rel=1e-12)
    assert s["residual_mean_mm"] < 0.1 * s["nominal_mean_mm"]
    assert len(m["planes"]) == 3 and np.array(m["planes"][0]["nominal_mm"], float).shape == (10, 10)
    res = tmp_path / "r.json"
    noisy_result.to_json(res)
    assert main(["errormap", "--model", "tx60", "--result", str(res), "--plot",
                 str(tmp_path / "m.png"), "--json", str(tmp_path / "m.json")]) == 0
    assert (tmp_path / "m.png").stat().st_size > 10000


def test_verify_plan_measured_reproduces_truth(tmp_path, model, noisy_campaign, noisy_result):
    """The truth (Table 2) plays the real robot: it executes the planned joints, its readings
    go through verify --measured, and the figures equal verify --truth to 1e-6 mm."""
    from conftest import execute_verify_plan
    truth_file, res = tmp_path / "truth.json", tmp_path / "r.json"
    from symcal.sim.truth import truth_to_json
    truth_to_json(noisy_campaign[1], truth_file)
    noisy_result.to_json(res)
    plan = tmp_path / "plan.csv"
    assert main(["verify", "--model", "tx60", "--result", str(res), "--plan-moves", str(plan)]) == 0
    true_p = model.with_deviations(noisy_campaign[1].deviations).nominal_vector()
    measured = tmp_path / "measured.csv"
    chain = Chain(model)
    execute_verify_plan(plan, measured, chain, true_p)
    header = next(l for l in measured.read_text().splitlines() if not l.startswith("#"))
    h = {c: i for i, c in enumerate(header.split(","))}
    assert main(["verify", "--measured", str(measured), "--json", str(tmp_path / "m.json")]) == 0
    assert main(["verify", "--model", "tx60", "--result", str(res), "--truth", str(truth_file),
                 "--json", str(tmp_path / "t.json")]) == 0
    m, t = (json.loads((tmp_path / f).read_text()) for f in ("m.json", "t.json"))
    for side in ("before", "after"):
        for proto in ("gauge", "configuration"):
            for stat in ("mean_mm", "max_mm"):
                assert abs(m[side][proto][stat] - t[side][proto][stat]) <= 1e-6
    # Round trip: compensate on the gauge-move targets reproduces the after figures.
    from symcal.use.verify import VerifySettings, gauge_statistics, plan_gauge_moves
    cal = model.with_deviations(noisy_result.deviations())
    s = VerifySettings()
    g = plan_gauge_moves(model, cal.nominal_vector(), s)
    n = len(g["lengths_mm"])
    home = np.tile(s.q_home, (n, 1))
    P = {}
    for end in ("a", "b"):
        out = compensate(model, cal, Targets(g[f"T{end}"], home, np.arange(n), "rpy", "plan"))
        q = np.array([r["q"] for r in out["rows"]])
        P[end] = chain.tool_pose(q, true_p)[:, :3, 3]
    stats = gauge_statistics(np.linalg.norm(P["a"] - P["b"], axis=1), g["lengths_mm"])
    assert abs(stats["mean_mm"] - t["after"]["gauge"]["mean_mm"]) <= 1e-6
    # a missing reading names the file, line and column
    text = measured.read_text().splitlines()
    k = next(i for i, l in enumerate(text) if l.startswith("configuration"))
    f = text[k].split(",")
    f[h["measured_x"]] = ""
    text[k] = ",".join(f)
    measured.write_text("\n".join(text) + "\n")
    from symcal.use.verify_plan import statistics_from_measured
    with pytest.raises(CampaignError, match=rf"line {k + 1}, column {h['measured_x'] + 1}: "
                                            "measured_x is empty"):
        statistics_from_measured(measured)


def test_calibrated_with_other_joints_or_names_is_refused(tmp_path, capsys, model, noisy_result):
    text = (__import__("symcal.kinematics.model", fromlist=["x"]).builtin_model_path("tx60")).read_text()
    five = text.replace(text[text.index("[[link]]          # joint 6"):text.index("# The camera")], "")
    (tmp_path / "five.toml").write_text(five)
    assert main(["compensate", "--model", "tx60", "--calibrated", str(tmp_path / "five.toml"),
                 "--table"]) == 2
    assert "5 joints, but the nominal model has 6" in capsys.readouterr().err
    res = tmp_path / "r.json"
    noisy_result.to_json(res)
    data = json.loads(res.read_text())
    data["parameters"]["a9"] = dict(data["parameters"]["a2"])
    res.write_text(json.dumps(data))
    assert main(["compensate", "--model", "tx60", "--result", str(res), "--table"]) == 2
    err = capsys.readouterr().err  # one line naming both files
    assert str(res) in err and "parameter 'a9' is not in tx60" in err


def test_verify_refuses_readings_copied_from_the_plan(tmp_path, noisy_result, capsys):
    """A plan whose reading columns were filled with its own planned values (the gauge
    length, the commanded x, y, z) is no measurement: exit 2, one line (it printed figures of
    0.0000 mm, exit 0)."""
    import csv

    res, plan, copied = tmp_path / "r.json", tmp_path / "plan.csv", tmp_path / "copied.csv"
    noisy_result.to_json(res)
    assert main(["verify", "--model", "tx60", "--result", str(res), "--plan-moves", str(plan)]) == 0
    lines = plan.read_text().splitlines()
    comments = [l for l in lines if l.startswith("#")]
    rows = list(csv.reader([l for l in lines if not l.startswith("#")]))
    at = {c: i for i, c in enumerate(rows[0])}
    for r in rows[1:]:
        if r[at["protocol"]] == "gauge" and r[at["point"]] == "end":
            r[at["measured_length"]] = r[at["length"]]
        elif r[at["protocol"]] == "configuration":
            for a in "xyz":
                r[at[f"measured_{a}"]] = r[at[a]]
    with open(copied, "w", newline="") as fh:
        fh.write("\n".join(comments) + "\n")
        csv.writer(fh).writerows(rows)
    capsys.readouterr()
    assert main(["verify", "--measured", str(copied), "--json", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err
    assert "not measurements" in err and str(copied) in err and err.count("\n") == 1
    assert not (tmp_path / "m.json").exists()
