"""Trust, part 3 (issue 35): too perfect is not calibrated, results that belong to their
inputs, table entries the data determine, joint-error results in every command, groups."""

import json

import numpy as np
import pytest

from symcal.cli.main import main
from symcal.fit.verdict import PHYSICAL_FLOOR_MM, not_measured


def test_the_floor_judges_every_measured_kind():
    assert not_measured({"point": 1e-12, "distance": 3e-12, "contact": None})
    assert not_measured({"point": 1e-12, "distance": 2 * PHYSICAL_FLOOR_MM}) is None
    assert not_measured({"point": None}) is None and not_measured(None) is None


def test_a_plan_that_was_never_measured_is_not_measured(tmp_path, capsys):
    """A plan's placeholders (x, y = 0, z = the stand-off) solve to the nominal model: verdict
    'not measured', exit 1, no model written (not even with --force)."""
    plan, out, cal = tmp_path / "plan.csv", tmp_path / "r.json", tmp_path / "cal.toml"
    spheres = tmp_path / "spheres.csv"
    spheres.write_text("name,x,y,z\nS1,420,-120,-150\nS2,420,120,-150\nS3,500,-60,-100\n")
    assert main(["plan", "--model", "tx60", "--spheres", str(spheres), "--n-poses", "30",
                 "--pairs", "4", "--candidates", "150", "--out", str(plan), "--quiet"]) == 0
    capsys.readouterr()
    rc = main(["solve", "--model", "tx60", "--data", str(plan), "--out", str(out),
               "--model-out", str(cal), "--force", "--quiet"])
    r = json.loads(out.read_text())
    err = capsys.readouterr().err
    assert rc == 1 and r["verdict"] == "not measured", r["verdict_reason"]
    assert "not measurements" in r["verdict_reason"] and not cal.exists()
    assert "estimated from the data" not in r["verdict_reason"] + err


import os
from pathlib import Path

MUKCA = Path(os.environ.get("SYMCAL_MUKCA")
             or Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca")
needs_data = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")


@pytest.fixture(scope="module")
def panda():
    from symcal.analysis.selection import select_identified
    from symcal.robots.urdf import model_from_urdf

    model, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    return select_identified(model)[0]


@needs_data
def test_a_contact_campaign_of_the_nominal_is_not_measured(panda):
    """Contact rows computed from the nominal robot (a contact plan, a copied nominal): 'not
    measured', and no contact sigma is said to be estimated from residuals of 0."""
    from symcal.analysis.selection import synthetic_contact_campaign
    from symcal.fit.identify import Identification

    c = synthetic_contact_campaign(panda, n_positions=3, rows=20, seed=1)
    r = Identification(panda, c).solve()
    assert r.success and r.verdict == "not measured", r.verdict_reason
    assert r.residuals["contact_rms_mm"] < PHYSICAL_FLOOR_MM
    assert not r.solver["sigma_contact_estimated"]
    assert "estimated from the data" not in r.verdict_reason
