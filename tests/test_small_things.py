"""Issue 35's smaller things, each through the command line where it was seen."""

import json
from pathlib import Path

import pytest

from symcal.cli.main import build_parser, main
from symcal.measurements.campaign_csv import campaign_from_csv, campaign_to_csv
from symcal.errors import CampaignError

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"


@pytest.fixture
def csv_lines(tmp_path, noisy_campaign):
    campaign_to_csv(noisy_campaign[0].subset(list(range(6))), tmp_path / "c.csv")
    return [x for x in (tmp_path / "c.csv").read_text().splitlines() if not x.startswith("#")]


def test_a_repeated_header_row_is_named(tmp_path, csv_lines):
    """Today: `unknown kind 'kind'`."""
    (tmp_path / "h.csv").write_text("\n".join(csv_lines[:3] + csv_lines[:1] + csv_lines[3:]))
    with pytest.raises(CampaignError, match="line 4, column 1: the header row again"):
        campaign_from_csv(tmp_path / "h.csv", 6)


@pytest.mark.parametrize("sep, name", [(";", "semicolons"), ("\t", "tabs")])
def test_another_separator_is_named(tmp_path, csv_lines, sep, name):
    (tmp_path / "s.csv").write_text("\n".join(x.replace(",", sep) for x in csv_lines))
    with pytest.raises(CampaignError, match=f"line 1: the fields are separated by {name}"):
        campaign_from_csv(tmp_path / "s.csv", 6)


def test_an_upper_case_header_is_read(tmp_path, csv_lines):
    (tmp_path / "u.csv").write_text("\n".join([csv_lines[0].upper()] + csv_lines[1:]))
    assert campaign_from_csv(tmp_path / "u.csv", 6).n_rows == 6


def _help(*command):
    p = build_parser()
    for name in command:
        p = next(a for a in p._actions if hasattr(a, "choices") and isinstance(a.choices, dict)
                 and name in a.choices).choices[name]
    return " ".join(p.format_help().split())


def test_the_help_gaps():
    solve, plan = _help("solve"), _help("plan")
    assert "'compliance'" in solve and "'compliance+h1'" in solve
    assert "[mm for lengths, deg for angles]" in solve
    for c in ("ds:", "a:", "task:", "e:"):
        assert c in plan, c
    assert "no default: needed with --sphere-candidates" in plan
    assert "direction x,y,z" in plan
    assert "default: the URDF's name with its chain" in _help("urdf", "import")
    top = " ".join(build_parser().format_help().split())
    assert "thin wrappers" not in top and "Exit status: 0" in top and "130 interrupted" in top


def test_the_report_suggests_urdf_export_only_for_an_imported_model(noisy_result):
    from dataclasses import replace

    from symcal.report.content import next_step

    assert noisy_result.verdict == "calibrated"
    assert "urdf export" not in next_step(noisy_result)  # the built-in TX60: no URDF
    imported = replace(noisy_result, model="panda (panda_link0 -> ball_link)")
    assert "urdf export" in next_step(imported)


@pytest.mark.skipif(not (MUKCA / "urdf" / "panda.urdf").exists(), reason="no MUKCa data")
def test_urdf_export_and_compensate_on_the_seven_axis_panda(tmp_path, capsys):
    """urdf export needed --tip again; compensate said 'closed-form IK needs 6 joints'."""
    import numpy as np

    urdf = MUKCA / "urdf" / "panda.urdf"
    assert main(["urdf", "import", str(urdf), "--tip", "ball_link", "--out",
                 str(tmp_path / "p.toml"), "--check", "20"]) == 0
    from symcal.kinematics.model_toml import load_model, model_to_toml

    nominal = load_model(tmp_path / "p.toml")  # a calibration of it: 0.2 mm off in a3
    model_to_toml(nominal.with_deviations({"a3": 0.2}), tmp_path / "cal.toml")
    assert main(["urdf", "export", "--model", str(tmp_path / "p.toml"), "--urdf", str(urdf),
                 "--out", str(tmp_path / "p.urdf")]) == 2  # the nominal itself: no calibration
    assert "not a calibration" in capsys.readouterr().err
    assert main(["urdf", "export", "--model", str(tmp_path / "cal.toml"), "--urdf", str(urdf),
                 "--out", str(tmp_path / "p.urdf")]) == 0  # no --tip: the model's own
    out = capsys.readouterr().out
    assert "ball_joint changed" in out
    err = float(out.split("configurations: ")[1].split()[0])
    assert err < 1e-6
    (tmp_path / "t.csv").write_text("x,y,z,rx,ry,rz\n400,0,300,180,0,0\n450,100,250,180,10,30\n")
    assert main(["compensate", "--model", str(tmp_path / "p.toml"), "--calibrated",
                 str(tmp_path / "cal.toml"), "--targets", str(tmp_path / "t.csv"), "--out",
                 str(tmp_path / "j.csv")]) == 0
    rows = [x.split(",") for x in (tmp_path / "j.csv").read_text().splitlines()
            if not x.startswith("#")]
    assert rows[0][-7:] == [f"q{i}" for i in range(1, 8)] and len(rows) == 3
    from symcal.kinematics.chain import Chain
    from symcal.kinematics.model_toml import load_model

    m = load_model(tmp_path / "cal.toml")  # the commands reach the targets on the calibration
    q = np.array([[float(v) for v in r[-7:]] for r in rows[1:]])
    P = Chain(m).tool_pose(q)[:, :3, 3]  # an independent check: FK of the commands
    assert np.allclose(P, [[400, 0, 300], [450, 100, 250]], atol=1e-6)


def test_camera_calibrate_labels_the_distortion():
    from symcal.cli.measure import DISTORTION_NAMES

    assert DISTORTION_NAMES[:5] == ("k1", "k2", "p1", "p2", "k3")  # OpenCV's order


def test_messages_for_common_slips(tmp_path, capsys):
    """A chessboard counted by its squares (10x7 squares, 9x6 inner corners) is named as
    that; a MUKCa position folder given for the robot's folder says to give its parent;
    --calibrated beside --result says 'not both'."""
    import cv2
    import numpy as np

    from symcal.cli.main import main

    sq, cols, rows = 40, 10, 7  # squares
    img = np.full((rows * sq + 160, cols * sq + 160), 255, np.uint8)
    for i in range(rows):
        for j in range(cols):
            if (i + j) % 2 == 0:
                img[80 + i * sq:80 + (i + 1) * sq, 80 + j * sq:80 + (j + 1) * sq] = 0
    names = []
    for k in range(3):
        names.append(str(tmp_path / f"b{k}.png"))
        cv2.imwrite(names[-1], img)
    assert main(["camera", "calibrate", "--board", "chessboard:10x7:25", *names,
                 "--out", str(tmp_path / "c.yaml")]) == 2
    assert "they show a 9x6 chessboard" in capsys.readouterr().err
    pos = tmp_path / "robot" / "front"
    pos.mkdir(parents=True)
    (pos / "hole_0.csv").write_text("0,0,0,0,0,0,0\n")
    assert main(["import", "mukca", str(pos), "--out", str(tmp_path / "m.csv")]) == 2
    assert "it is a position folder" in capsys.readouterr().err
    assert main(["errormap", "--model", "tx60", "--calibrated", str(tmp_path / "x.toml"),
                 "--result", str(tmp_path / "x.json")]) == 2
    assert "not both" in capsys.readouterr().err


def test_a_camera_simulation_of_an_arm_without_the_closed_form_names_the_other_kinds(
        tmp_path, capsys):
    """`simulate --model tx60_rail` (7 joints) with the default camera kind: one line naming
    the model and the kinds it can simulate (it named an internal model path and reason)."""
    from symcal.cli.main import main

    assert main(["simulate", "--model", "tx60_rail", "--out", str(tmp_path / "c.csv"),
                 "--truth", str(tmp_path / "t.json")]) == 2
    err = capsys.readouterr().err
    assert "--model tx60_rail" in err and "--kind contact, tracker or tracker_pose" in err
    assert "symcal/models" not in err and not (tmp_path / "c.csv").exists()


def test_a_station_name_with_a_slash_is_named(tmp_path, capsys):
    """`import motive --station a/b`: the option is named (it blamed the take's line 2)."""
    from symcal.cli.main import main

    for f in ("t.csv", "l.csv"):
        (tmp_path / f).write_text("x\n")
    for bad in ("a/b", ""):
        assert main(["import", "motive", "--take", str(tmp_path / "t.csv"), "--poses",
                     str(tmp_path / "l.csv"), "--station", bad, "--out",
                     str(tmp_path / "m.csv")]) == 2
        assert f"--station {bad!r}" in capsys.readouterr().err


def test_evaluate_of_camera_rows_points_to_verify(tmp_path, capsys):
    """`evaluate` of a camera campaign: the message says what it takes and where camera
    campaigns are judged (it said only 'no contact rows to evaluate')."""
    from symcal.cli.main import main

    (tmp_path / "c.csv").write_text("kind,group,q1,q2,q3,q4,q5,q6,x,y,z,length\n"
                                    + "point,S1,0,10,90,0,45,0,0.1,0.2,150,\n" * 3)
    assert main(["evaluate", "--model", "tx60", "--data", str(tmp_path / "c.csv")]) == 2
    err = capsys.readouterr().err
    assert "its rows: point" in err and "symcal verify" in err


def test_a_chain_the_selection_cannot_seat_points_to_all(tmp_path, capsys):
    """A valid URDF whose chain cannot reach one point in many configurations (3 joints, the
    first axis along y): the selection's synthetic campaign fails, and the message names the
    file and suggests --all, which imports it."""
    from symcal.cli.main import main
    from test_identified_set import _THREE_R

    (tmp_path / "y.urdf").write_text(_THREE_R.replace('axis xyz="0 0 1"', 'axis xyz="0 1 0"', 1))
    args = ["urdf", "import", str(tmp_path / "y.urdf"), "--base", "base", "--tip", "tip",
            "--out", str(tmp_path / "y.toml")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "y.urdf" in err and "--all marks every candidate parameter" in err
    assert main([*args, "--all"]) == 0
