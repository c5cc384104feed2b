"""docs/howto/camera_cell.md: every ```bash block runs as written, in order, in an empty
folder (the exit code each comment gives), and what it says it writes is there."""

import csv
import json
from pathlib import Path

import numpy as np

from test_readme_runs import run_document, shell_commands

DOC = Path(__file__).resolve().parents[1] / "docs" / "howto" / "camera_cell.md"


def test_the_guide_runs_as_written(tmp_path):
    commands = run_document(DOC, tmp_path)
    assert [c.split()[1] for _, c, _ in commands] == [
        "example-cell", "camera", "camera", "locate", "plan", "example-cell", "measure",
        "solve", "camera", "measure", "solve"]
    # the hand-eye on the nominal arm says the arm is off, and writes the start
    assert json.loads((tmp_path / "handeye.json").read_text())["verdict"] == "arm errors"
    assert (tmp_path / "cell.toml").exists()
    # on the nominal arm (verdict 'arm errors') the spheres are a start: within 10 mm, the
    # views of the plan then see them (the std holds for an 'ok' mount: test_locate.py)
    truth = json.loads((tmp_path / "cell_truth.json").read_text())["spheres"]
    with (tmp_path / "spheres.csv").open() as fh:
        rows = {r["name"]: r for r in csv.DictReader(l for l in fh if not l.startswith("#"))}
    for g, P in truth.items():
        got = np.array([float(rows[g][k]) for k in "xyz"])
        assert np.linalg.norm(got - P) < 10, (g, got - P)
    data = json.loads((tmp_path / "poses.json").read_text())
    assert data["below_margin"] == [] and data["approaches"] >= 4
    assert (tmp_path / "poses_images.csv").exists()
    # the simulated robot's images measured, and one round on the calibrated arm: calibrated
    assert json.loads((tmp_path / "result2.json").read_text())["verdict"] == "calibrated"
    he2 = json.loads((tmp_path / "handeye2.json").read_text())
    assert he2["verdict"] == "arm errors" and (tmp_path / "cam2.yaml").exists()


def test_every_step_of_the_guide_is_a_command_that_runs():
    text = DOC.read_text()
    assert len(shell_commands(DOC)) == 11


def test_an_interrupted_recording_leaves_the_folder_as_it_was(tmp_path, monkeypatch, capsys):
    """example-cell --record writes its images together at the end: Ctrl-C after two images
    is exit 130 with no image written and the good one already there untouched; a folder
    that holds another file of one of its names is refused without --force."""
    import cv2

    from symcal.cli.main import main

    q = "0,10,90,0,45,0"
    (tmp_path / "p.csv").write_text("image,kind,group,q1,q2,q3,q4,q5,q6,length\n" + "".join(
        f"step{k:03d}.png,point,S{k % 4 + 1},{q},\n" for k in range(1, 6)))
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "step001.png").write_text("the good one")
    calls, real = [], cv2.imwrite

    def imwrite(path, img):
        calls.append(path)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(path, img)

    monkeypatch.setattr(cv2, "imwrite", imwrite)
    assert main(["example-cell", "--record", str(tmp_path / "p.csv"), "--out",
                 str(tmp_path / "images")]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "images").iterdir()) == ["step001.png"]
    assert (tmp_path / "images" / "step001.png").read_text() == "the good one"
    monkeypatch.setattr(cv2, "imwrite", real)
    # the folder holds another step001.png: refused (nothing written) unless --force
    assert main(["example-cell", "--record", str(tmp_path / "p.csv"), "--out",
                 str(tmp_path / "images")]) == 2
    assert "step001.png" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "images").iterdir()) == ["step001.png"]
    assert main(["example-cell", "--record", str(tmp_path / "p.csv"), "--out",
                 str(tmp_path / "images"), "--force"]) == 0
    assert len(list((tmp_path / "images").glob("step*.png"))) == 5
