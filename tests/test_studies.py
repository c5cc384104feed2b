"""The studies stay runnable through the public API (small settings)."""

import importlib
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"


@pytest.fixture(autouse=True)
def studies_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(STUDIES))
    monkeypatch.setenv("MPLBACKEND", "Agg")


@pytest.mark.parametrize("name, extra, outputs", [
    ("fig09_focus", [], ["fig09_focus.png", "fig09_focus.json"]),
    ("table2", [], ["table2.md"]),
    ("fig08_collapse", ["--iterations", "4"], ["fig08_collapse.png"]),
    ("fig10_fig12_noise", ["--draws", "1"], ["fig10_fig12_noise.png"]),
])
def test_study_runs(tmp_path, name, extra, outputs, capsys):
    mod = importlib.import_module(name)
    mod.main(["--out", str(tmp_path), "--seed", "1", *extra])
    for f in outputs:
        assert (tmp_path / f).stat().st_size > 0, f
    assert capsys.readouterr().out.strip()


def test_fig09_shows_the_focus_effect(tmp_path):
    import json
    mod = importlib.import_module("fig09_focus")
    mod.main(["--out", str(tmp_path)])
    r = json.loads((tmp_path / "fig09_focus.json").read_text())
    fixed, changed = r["fixed focus (150 mm)"], r["changed focus (150 / 200 mm)"]
    # A second focal length improves the joint-5 and camera parameters by far.
    for n in ("theta5", "alpha5", "theta7", "a7"):
        assert fixed["std"][n] > 5 * changed["std"][n], n
    assert fixed["condition_number"] > 5 * changed["condition_number"]


def test_plan_real_equivalent_size_interpolates_the_random_medians():
    mod = importlib.import_module("plan_real")
    random = {str(k): {"consistency_median_mm": v} for k, v in
              ((15, 0.40), (30, 0.30), (60, 0.20), (120, 0.18))}
    assert mod.equivalent_size(0.25, random) == pytest.approx(45.0)  # halfway 30 -> 60
    assert mod.equivalent_size(0.45, random) == 15.0   # no worse than the smallest drawn
    assert mod.equivalent_size(0.19, random) == pytest.approx(90.0)
    assert mod.equivalent_size(0.10, random) is None   # even all the rows do not match
