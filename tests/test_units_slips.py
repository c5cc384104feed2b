"""Unit slips the first sweeps missed: sds typed in metres (the 1 um floor), the tracker and
orientation options, angles in radians whose range starts at 0, board squares, joint angles
in radians (options and files), [bounds] half-widths, and tracker rows in metres."""

import numpy as np
import pytest

from symcal.cli.main import main
from symcal.errors import InputError
from symcal.measurements.campaign_csv import campaign_from_csv
from symcal.measurements.checks import likely_unit_mistakes
from symcal.measurements.units import check_joint_units, check_value

SOLVE = ["solve", "--model", "tx60", "--data", "{d}/in.csv", "--out", "{d}/out.csv"]
SIM = ["simulate", "--model", "tx60", "--out", "{d}/out.csv", "--truth", "{d}/t.json"]
PLAN = ["plan", "--model", "tx60", "--spheres", "{d}/in.csv", "--out", "{d}/out.csv"]
CONTACT = PLAN + ["--kind", "contact", "--sockets", "{d}/in.csv", "--rows", "20"]
MEASURE = ["measure", "--camera", "{d}/in.csv", "--diameter", "25.4", "{d}/in.csv",
           "--out", "{d}/out.csv"]

SLIPS = [  # argv, what the line names, the likely unit; each passed before this change
    (SOLVE + ["--sigma", "0.00002"], "--sigma 2e-05", "metres? symcal reads mm"),
    (SOLVE + ["--sigma-contact", "0.0001"], "--sigma-contact 0.0001", "metres?"),
    (SOLVE + ["--sigma-spacing", "0.00001"], "--sigma-spacing 1e-05", "metres?"),
    (SOLVE + ["--max-sigma-contact", "0.003"], "--max-sigma-contact 0.003", "metres?"),
    (["analyze", "--model", "tx60", "--data", "{d}/in.csv", "--sigma", "0.00002"],
     "--sigma 2e-05", "metres?"),
    (PLAN + ["--sigma", "0.00002"], "--sigma 2e-05", "metres?"),
    (SIM + ["--sigma", "0.00002"], "--sigma 2e-05", "metres?"),
    (MEASURE + ["--max-std", "0.000015"], "--max-std 1.5e-05", "metres?"),
    (SOLVE + ["--tracker-sigma", "0.00002"], "--tracker-sigma 2e-05", "metres?"),
    (SOLVE + ["--tracker-ppm", "5000"], "--tracker-ppm 5000", "nm/m?"),
    (SOLVE + ["--tracker-ppm", "0.000005"], "--tracker-ppm 5e-06", "a fraction?"),
    (SOLVE + ["--tracker-ppm", "0.005"], "--tracker-ppm 0.005", "mm/m?"),
    (SOLVE + ["--tracker-sigma-angle", "0.000175"], "--tracker-sigma-angle 0.000175",
     "radians?"),
    (SIM + ["--kind", "tracker_pose", "--sigma-angle", "0.0001"], "--sigma-angle 0.0001",
     "radians?"),
    (SIM + ["--kind", "tracker", "--ppm", "-1"], "--ppm -1", "0 or more"),
    (PLAN + ["--min-wrist", "0.17"], "--min-wrist 0.17", "radians?"),
    (CONTACT + ["--margin", "0.087"], "--margin 0.087", "radians?"),
    (PLAN + ["--z-min", "-0.2"], "--z-min -0.2", "metres?"),
    (PLAN + ["--approach", "0.1"], "--approach 0.1", "metres?"),
    (PLAN + ["--approach", "1e9"], "--approach 1e+09", "a unit far too small?"),
    (["camera", "calibrate", "--board", "chessboard:9x6:0.025", "{d}/in.csv", "--out",
      "{d}/out.csv"], "--board chessboard:9x6:0.025", "metres?"),
    (["camera", "calibrate", "--board", "chessboard:9x6:25000", "{d}/in.csv", "--out",
      "{d}/out.csv"], "--board chessboard:9x6:25000", "micrometres?"),
    (["camera", "handeye", "--model", "tx60", "--camera", "{d}/in.csv", "--board",
      "chessboard:9x6:25", "--joints", "{d}/in.csv", "{d}/in.csv", "--out", "{d}/out.csv",
      "--corner-noise", "0"], "--corner-noise 0", "must be positive"),
    (["import", "motive", "--take", "{d}/in.csv", "--poses", "{d}/in.csv", "--out",
      "{d}/out.csv", "--min-frames", "0"], "--min-frames 0", "1 or more"),
]


@pytest.mark.parametrize("argv, names, unit", SLIPS, ids=[s[1] for s in SLIPS])
def test_a_slip_is_one_line_before_any_work(tmp_path, capsys, argv, names, unit):
    (tmp_path / "in.csv").write_text("x\n")  # never read: the check comes first
    code = main([a.format(d=tmp_path) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert names in err[0] and unit in err[0], err[0]
    assert not (tmp_path / "out.csv").exists()


def test_plausible_values_and_the_legal_zeros_pass():
    for q, v in (("sigma", 0.001), ("sigma", 0.02), ("sigma_angle", 0.01), ("ppm", 5.0),
                 ("ppm", 0.0), ("wrist", 0.0), ("wrist", 10.0), ("margin", 0.0),
                 ("margin", 5.0), ("approach", 100.0), ("square", 25.0),
                 ("corner_noise", 0.3)):
        check_value(v, q, "--x")
    for q, v in (("sigma", 0.0), ("sigma_angle", 0.0), ("corner_noise", 0.0)):
        with pytest.raises(InputError, match="positive"):
            check_value(v, q, "--x")


def test_a_noise_free_simulation_keeps_its_zeros(tmp_path, capsys):
    code = main(["simulate", "--model", "tx60", "--kind", "tracker_pose", "--sigma", "0",
                 "--ppm", "0", "--sigma-angle", "0", "--poses", "8", "--out",
                 str(tmp_path / "c.csv"), "--truth", str(tmp_path / "t.json")])
    assert code == 0, capsys.readouterr().err
    c = campaign_from_csv(tmp_path / "c.csv")
    assert c.n_rows == 8


def test_a_reference_in_radians_is_named_not_refused(tmp_path, capsys, noisy_result):
    """One pose cannot tell radians from degrees near home: a warning, and the run goes on."""
    noisy_result.to_json(tmp_path / "r.json")
    (tmp_path / "t.csv").write_text("x,y,z,rx,ry,rz\n400,0,300,180,0,0\n")
    for reference in ("0,0.5,1.7,0,0.9,0", "0,0,0,0,3,0"):
        code = main(["compensate", "--model", "tx60", "--result", str(tmp_path / "r.json"),
                     "--targets", str(tmp_path / "t.csv"), "--out", str(tmp_path / "j.csv"),
                     "--reference", reference])
        err = capsys.readouterr().err
        assert code == 0 and "--reference: every joint angle lies within" in err, err
        assert "radians?" in err and (tmp_path / "j.csv").exists()


@pytest.mark.parametrize("reference, needle", [
    ("0,30,100,0,50,9000", "beyond any joint"),
    ("0,30,100,0,50,nan", "--reference: nan is not finite"),
])
def test_compensate_reference_slips(tmp_path, capsys, noisy_result, reference, needle):
    noisy_result.to_json(tmp_path / "r.json")
    (tmp_path / "t.csv").write_text("x,y,z,rx,ry,rz\n400,0,300,180,0,0\n")
    code = main(["compensate", "--model", "tx60", "--result", str(tmp_path / "r.json"),
                 "--targets", str(tmp_path / "t.csv"), "--out", str(tmp_path / "j.csv"),
                 "--reference", reference])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "j.csv").exists()


def test_joint_files_in_radians_are_named(tmp_path, model):
    from symcal.cli._plan_inputs import task_poses

    rng = np.random.default_rng(0)
    q = rng.uniform(-90, 90, (20, model.n_joints))
    f = tmp_path / "task.csv"
    f.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(",".join(map(str, r)) + "\n" for r in q))
    np.testing.assert_allclose(task_poses(f, model), q, rtol=1e-12)  # degrees pass
    f.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(",".join(map(str, r)) + "\n"
                                                  for r in np.radians(q)))
    with pytest.raises(InputError, match="task.csv.*radians?"):
        task_poses(f, model)
    # the handeye and locate joints files use the same check (cli/cell.py)
    with pytest.raises(InputError, match="he.csv.*radians?"):
        check_joint_units(np.radians(q), model, "he.csv")
    check_joint_units(np.zeros((1, model.n_joints)), model, "home")  # the home pose passes


@pytest.mark.parametrize("toml, needle", [
    ("[bounds]\nlength = 0.003\nangle = 2\n", "bounds.length.*metres?"),
    ("[bounds]\nlength = 3\nangle = 0.00873\n", "bounds.angle.*radians?"),
])
def test_bounds_half_widths_in_metres_or_radians(tmp_path, capsys, toml, needle):
    (tmp_path / "b.toml").write_text(toml)
    (tmp_path / "c.csv").write_text("x\n")
    code = main(["solve", "--model", "tx60", "--data", str(tmp_path / "c.csv"), "--out",
                 str(tmp_path / "r.json"), "--bounds", str(tmp_path / "b.toml")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    import re
    assert re.search(needle, err[0]), err[0]


def test_tracker_rows_in_metres_are_named(tmp_path, model, capsys):
    assert main(["simulate", "--model", "tx60", "--kind", "tracker", "--poses", "20", "--out",
                 str(tmp_path / "c.csv"), "--truth", str(tmp_path / "t.json")]) == 0
    c = campaign_from_csv(tmp_path / "c.csv")
    assert not any("metres" in s for s in likely_unit_mistakes(model, c))
    m = likely_unit_mistakes(model, c.with_xyz(c.xyz / 1000.0))
    assert any("tracker targets" in s and "metres?" in s for s in m), m


def test_a_sockets_file_error_says_socket(tmp_path, capsys):
    (tmp_path / "s.csv").write_text("name,x,y,z\nP1,400,0,0\nP1,500,0,0\n")
    code = main(["plan", "--model", "tx60", "--kind", "contact", "--sockets",
                 str(tmp_path / "s.csv"), "--rows", "20", "--out", str(tmp_path / "p.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "socket 'P1' is listed twice" in err[0], err


def _three_joint_urdf(j1_type="revolute", j1_axis="0 0 1", lim1=("-3", "3"), lim23=("-2", "2")):
    return f"""<robot name="r"><link name="base"/><link name="l1"/><link name="l2"/>
<link name="l3"/><link name="tip"/>
<joint name="j1" type="{j1_type}"><parent link="base"/><child link="l1"/>
<origin xyz="0 0 0.3"/><axis xyz="{j1_axis}"/>
<limit lower="{lim1[0]}" upper="{lim1[1]}" effort="1" velocity="1"/></joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
<origin xyz="0 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
<limit lower="{lim23[0]}" upper="{lim23[1]}" effort="1" velocity="1"/></joint>
<joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
<origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
<limit lower="{lim23[0]}" upper="{lim23[1]}" effort="1" velocity="1"/></joint>
<joint name="tj" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""


def test_urdf_limits_in_degrees_or_mm_are_refused(tmp_path):
    """A URDF's angles are radians and its lengths metres: revolute limits of +-170 (54
    turns read as radians) and a rail's travel of 2000 (2 km read as metres) are refused,
    naming the joint and the likely unit; the public files' +-999999 (no limit) is not a
    unit slip (a revolute joint then gets +-360 deg, as a continuous one)."""
    from symcal.errors import InputError
    from symcal.robots.urdf import model_from_urdf

    p = tmp_path / "r.urdf"
    p.write_text(_three_joint_urdf(lim1=("-170", "170"), lim23=("-120", "120")))
    with pytest.raises(InputError, match=r"joint 'j1': limits -170 to 170 rad are 54 turns: "
                                         "they look like degrees"):
        model_from_urdf(p, "tip", base="base")
    p.write_text(_three_joint_urdf("prismatic", "1 0 0", ("0", "2000")))
    with pytest.raises(InputError, match=r"prismatic joint 'j1'.*travel of 2000 m.*look like mm"):
        model_from_urdf(p, "tip", base="base")
    p.write_text(_three_joint_urdf(lim1=("-999999", "999999")))
    model, _ = model_from_urdf(p, "tip", base="base")
    assert list(model.limits[0]) == [-360.0, 360.0]
    p.write_text(_three_joint_urdf(lim1=("-6.2832", "6.2832")))  # +-2 pi: one turn each way
    model, _ = model_from_urdf(p, "tip", base="base")
    assert model.limits[0][1] == pytest.approx(360.0, abs=0.01)
