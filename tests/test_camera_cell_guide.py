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
