"""Units at every door: each unit slip is one line naming the likely unit, exit 2, no output."""

import numpy as np
import pytest

from symcal.measurements.campaign_csv import campaign_to_csv
from symcal.cli.main import main
from symcal.measurements.units import check_value

MUKCA_P3 = "../shared/data/mukca/data/panda_3"

SLIPS = [
    (["simulate", "--model", "tx60", "--out", "{d}/c.csv", "--truth", "{d}/t.json",
      "--standoffs", "0.15,0.2"], "--standoffs 0.15", "metres?"),
    (["simulate", "--model", "tx60", "--out", "{d}/c.csv", "--truth", "{d}/t.json",
      "--sigma", "20"], "--sigma 20", "micrometres?"),
    (["simulate", "--model", "tx60", "--kind", "contact", "--out", "{d}/c.csv",
      "--truth", "{d}/t.json", "--spacing", "0.05"], "--spacing 0.05", "metres?"),
    (["import", "mukca", "{d}", "--spacing", "0.05", "--out", "{d}/c.csv"], "--spacing 0.05",
     "metres?"),
    (["measure", "--camera", "{d}/cam.yaml", "--diameter", "0.0254", "{d}/i.png",
      "--out", "{d}/c.csv"], "--diameter 0.0254", "metres?"),
    (["solve", "--model", "tx60", "--data", "{d}/in.csv", "--out", "{d}/c.csv",
      "--sigma-spacing", "10"], "--sigma-spacing 10", "micrometres?"),
    (["solve", "--model", "tx60", "--data", "{d}/in.csv", "--out", "{d}/c.csv",
      "--bound", "a2=-3000:3000"], "--bound a2=-3000:3000", "micrometres?"),
    (["plan", "--model", "tx60", "--spheres", "{d}/in.csv", "--out", "{d}/c.csv",
      "--standoffs", "0.15,0.2"], "--standoffs 0.15", "metres?"),
]


@pytest.mark.parametrize("argv, names, unit", SLIPS, ids=[s[1] for s in SLIPS])
def test_a_unit_slip_is_one_line_and_no_output(tmp_path, capsys, argv, names, unit):
    (tmp_path / "in.csv").write_text("x\n")
    code = main([a.format(d=tmp_path) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert names in err[0] and unit in err[0], err[0]
    assert not (tmp_path / "c.csv").exists() and not (tmp_path / "t.json").exists()


@pytest.mark.parametrize("rows, unit", [
    ("0.4,0,-0.1,180,0,0\n0.42,0.05,-0.08,180,10,30\n", "metres?"),
    ("400,0,-100,3.14,0,0\n420,-50,-80,3.0,0.17,0.5\n", "radians?"),
])
def test_compensate_targets_in_the_wrong_units(tmp_path, capsys, noisy_result, rows, unit):
    noisy_result.to_json(tmp_path / "r.json")
    (tmp_path / "t.csv").write_text("x,y,z,rx,ry,rz\n" + rows)
    code = main(["compensate", "--model", "tx60", "--result", str(tmp_path / "r.json"),
                 "--targets", str(tmp_path / "t.csv"), "--out", str(tmp_path / "j.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and unit in err[0], err
    assert not (tmp_path / "j.csv").exists()


def test_metres_camera_campaign_writes_no_calibrated_model(tmp_path, capsys, noisy_campaign):
    c = noisy_campaign[0]
    campaign_to_csv(c.with_xyz(c.xyz / 1000.0), tmp_path / "m.csv")
    code = main(["solve", "--model", "tx60", "--data", str(tmp_path / "m.csv"), "--out",
                 str(tmp_path / "r.json"), "--model-out", str(tmp_path / "cal.toml"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and "metres?" in err and not (tmp_path / "cal.toml").exists()


def test_plausible_values_pass_and_ranges_hold():
    for q, v in (("standoff", 150), ("sigma", 0.02), ("spacing", 50), ("diameter", 25.4),
                 ("bound", -5.0)):
        check_value(v, q, "--x")
    with pytest.raises(ValueError, match="positive"):
        check_value(0.0, "sigma", "--sigma")
    with pytest.raises(ValueError, match="finite"):
        check_value(np.nan, "spacing", "--spacing")
