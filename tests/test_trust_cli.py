"""The defects a new user's run found: each one, through the command line where it was seen."""

import os
import stat

import numpy as np
import pytest

from symcal.measurements.campaign import Campaign
from symcal.measurements.campaign_csv import campaign_to_csv
from symcal.cli.main import main
from symcal.errors import CampaignError


def _one_line_error(capsys, *needles):
    err = capsys.readouterr().err
    lines = [l for l in err.splitlines() if l.startswith("symcal: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("content, needle", [
    ("", "the camera file is empty"),
    ("%YAML:1.0\ncamera_matrix: [1, 2\n", "line 2"),
    ("%YAML:1.0\nimage_width: 640\n", "missing key 'camera_matrix'"),
    ('{"camera_matrix": [[1, 0, 2], [0, 1, 2]], "distortion_coefficients": [0, 0, 0, 0], '
     '"image_width": 64, "image_height": 48}', "camera_matrix: expected 3x3"),
    ('{"camera_matrix": "K"', "line 1"),
])
def test_bad_camera_files_are_one_line_errors(tmp_path, capsys, content, needle):
    cam = tmp_path / "cam.yaml"
    cam.write_text(content)
    img = tmp_path / "a.png"
    img.write_bytes(b"")
    assert main(["measure", "--camera", str(cam), "--diameter", "25.4", str(img),
                 "--out", str(tmp_path / "m.csv")]) == 2
    _one_line_error(capsys, str(cam), needle)
    assert not (tmp_path / "m.csv").exists()


def test_plain_json_camera_and_missing_image(tmp_path, capsys):
    cam = tmp_path / "cam.json"
    cam.write_text('{"camera_matrix": [[2500, 0, 1023.5], [0, 2500, 767.5], [0, 0, 1]], '
                   '"distortion_coefficients": [0, 0, 0, 0], "image_width": 2048, '
                   '"image_height": 1536}')
    rc = main(["measure", "--camera", str(cam), "--diameter", "25.4",
               str(tmp_path / "nothere.png"), "--out", str(tmp_path / "m.csv")])
    assert rc == 2  # nothing measured: an error, and nothing written
    err = capsys.readouterr().err
    assert "nothere.png: missing file" in err and "nothing written" in err
    assert not (tmp_path / "m.csv").exists()


def test_demo_out_onto_a_file(tmp_path, capsys):
    target = tmp_path / "campaign.csv"
    target.write_text("keep me")
    assert main(["demo", "--out", str(target)]) == 2
    _one_line_error(capsys, "exists and is not a folder")
    assert target.read_text() == "keep me"


def test_outputs_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        assert main(["simulate", "--model", "tx60", "--out", str(tmp_path / "c.csv"), "--truth",
                     str(tmp_path / "t.json"), "--poses-per-sphere", "5", "--pairs", "2"]) == 0
        os.umask(0o027)
        assert main(["simulate", "--model", "tx60", "--out", str(tmp_path / "c2.csv"), "--truth",
                     str(tmp_path / "t2.json"), "--poses-per-sphere", "5", "--pairs", "2"]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "c.csv").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "t.json").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "c2.csv").stat().st_mode) == 0o640


def test_rank_warning_printed_once(tmp_path, capsys, model):
    from symcal.sim.simulate import SimulationSettings, simulate_campaign
    c = simulate_campaign(model, None, SimulationSettings(n_pairs=0, seed=5))[0]
    campaign_to_csv(c, tmp_path / "po.csv")
    assert main(["solve", "--model", "tx60", "--data", str(tmp_path / "po.csv"),
                 "--out", str(tmp_path / "r.json"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("rank deficient") == 1


def test_messages_show_no_numpy_repr():
    c = Campaign(np.array(["distance"] * 3), np.array(["D1"] * 3), np.zeros((3, 6)),
                 np.zeros((3, 3)), np.full(3, 100.0), np.arange(2, 5), "x.csv")
    with pytest.raises(CampaignError) as exc:
        c.validate(6)
    assert "'D1' has 3 rows" in str(exc.value) and "np." not in str(exc.value)


def test_simulate_spheres_zero_warns(tmp_path, capsys):
    assert main(["simulate", "--model", "tx60", "--out", str(tmp_path / "c.csv"), "--truth",
                 str(tmp_path / "t.json"), "--spheres", "0", "--pairs", "12"]) == 0
    assert "--spheres 0: no point constraints" in capsys.readouterr().err
