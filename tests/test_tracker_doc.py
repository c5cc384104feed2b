"""docs/howto/tracker.md runs as written: every ```bash block in order, in an empty folder,
with the installed ``symcal``; exit codes as the text says, the files it names written."""

from pathlib import Path

from test_readme_runs import run_document

ROOT = Path(__file__).resolve().parents[1]


def test_tracker_tutorial_runs(tmp_path):
    commands = run_document(ROOT / "docs" / "howto" / "tracker.md", tmp_path)
    assert len(commands) == 17
    import json
    r = json.loads((tmp_path / "result.json").read_text())
    assert r["verdict"] == "calibrated" and set(r["instruments"]["stations"]) == {"S1", "S2"}
    assert json.loads((tmp_path / "few_result.json").read_text())["verdict"] == \
        "not identifiable"
    rail = json.loads((tmp_path / "irb_rail_result.json").read_text())  # a URDF's rail
    assert rail["verdict"] == "calibrated" and "alpha1" in rail["parameters"]
