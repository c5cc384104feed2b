"""paper_figures/: the committed README is what its JSONs render to; the whole set regenerates."""

import importlib
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIGS = ROOT / "paper_figures"
STUDIES = ROOT / "studies"
EXPECTED = ["fig06_edge_fit.png", "vision_bias.png", "fig07_initial_centre.png", "fig08_collapse.png",
            "fig09_focus.png", "fig10_fig12_noise.png", "fig11_scale_drift.png", "table2.md",
            "fig13_fig14_verify.png", "error_budget.png", "error_budget.md", "plan_gain.png",
            "plan_real.png", "plan_real.md"]


@pytest.fixture(autouse=True)
def studies_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(STUDIES))
    monkeypatch.setenv("MPLBACKEND", "Agg")


def test_committed_readme_is_the_rendering_of_the_committed_jsons():
    paper_readme = importlib.import_module("paper_readme")
    assert (FIGS / "README.md").read_text() == paper_readme.render(FIGS)


def test_readme_numbers_come_from_the_jsons():
    """Spot checks, independent of the renderer: a few numbers of the table, from the JSONs."""
    text = (FIGS / "README.md").read_text()
    v = json.loads((FIGS / "fig09_focus.json").read_text())
    assert f"condition number {v['fixed focus (150 mm)']['condition_number']:.0f}" in text
    b = json.loads((FIGS / "error_budget.json").read_text())["cells"]["real-arm cell"]
    assert f"{b['gauge_after_mm']:.3f} mm (gauge moves)" in text
    g = json.loads((FIGS / "plan_gain.json").read_text())
    assert f"D-efficiency {g['plan']['efficiency']:.3f}" in text


def test_committed_figures_exist_and_are_small():
    for name in EXPECTED:
        p = FIGS / name
        assert p.is_file(), name
        if p.suffix == ".png":
            assert p.stat().st_size <= 320_000, (name, p.stat().st_size)


def test_every_paper_figure_has_a_row():
    text = (FIGS / "README.md").read_text()
    for fig in ("Fig. 6", "Fig. 7", "Fig. 8", "Fig. 9", "Figs. 10 and 12", "Fig. 11", "Table 2",
                "Figs. 13 and 14"):
        assert re.search(rf"^\| {re.escape(fig)}", text, re.M), fig


def test_run_all_quick_regenerates_everything(tmp_path, capsys):
    run_all = importlib.import_module("run_all")
    run_all.main(["--quick", "--out", str(tmp_path), "--jobs", "1"])
    for name in EXPECTED:
        assert (tmp_path / name).stat().st_size > 0, name
    paper_readme = importlib.import_module("paper_readme")
    text = (tmp_path / "README.md").read_text()
    assert text == paper_readme.render(tmp_path)
    assert text.count("\n| ") >= 9
    assert "all done" in capsys.readouterr().out


def test_dial_tip_lever_error_is_linear_in_the_lever():
    """The touch protocol's distance error comes from the real orientation turning between
    the touches: with no other source it is zero for a zero lever and, to first order,
    proportional to the lever (50 mm against 100 mm: a factor 2 within 3%)."""
    error_budget = importlib.import_module("error_budget")
    from symcal.sim.montecarlo import draw_rng

    out = {}
    for lever in (1e-9, 50.0, 100.0):
        study = error_budget.BudgetStudy({"dial_tip": lever}, seed=0)
        state = study.setup()
        out[lever] = study.draw(state, 0, draw_rng(1, 0))
    assert out[1e-9]["gauge_after_mm"] < 1e-6
    assert out[50.0]["gauge_after_mm"] > 0.05
    assert abs(out[100.0]["gauge_after_mm"] / out[50.0]["gauge_after_mm"] - 2) < 0.06
    # the joints, hence the scatter, do not see the dial gauge
    assert out[100.0]["scatter_after_mm"] == out[1e-9]["scatter_after_mm"]
