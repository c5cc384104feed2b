"""Every number a user types is unit-checked: each option with a length, an angle or a count,
the readings of verify --measured, the gauge lengths of a campaign, and a bound that holds a
parameter far from where the data put it."""

import json

import numpy as np
import pytest

from symcal.cli.main import main
from symcal.kinematics.chain import Chain
from symcal.measurements.campaign_csv import campaign_to_csv

PLAN = ["plan", "--model", "tx60", "--spheres", "{d}/s.csv", "--out", "{d}/out.csv"]
VERIFY = ["verify", "--result", "{d}/r.json", "--truth", "{d}/t.json"]
SOLVE = ["solve", "--model", "tx60", "--data", "{d}/c.csv", "--out", "{d}/out.csv"]

SLIPS = [  # argv, what the line names, the likely unit
    (PLAN + ["--gauges", "0.1,0.2"], "--gauges 0.1,0.2", "metres?"),
    (PLAN + ["--max-tilt", "0.7"], "--max-tilt 0.7", "radians?"),
    (PLAN + ["--sphere-grid", "0.3,0.5,-0.2,0.2,-0.1,0.05", "--n-spheres", "4"],
     "--sphere-grid", "metres?"),
    (PLAN + ["--kind", "contact", "--sockets", "{d}/s.csv", "--rows", "20", "--margin", "-5"],
     "--margin -5", "0 or more"),
    (PLAN + ["--n-poses", "0"], "--n-poses 0", "1 or more"),
    (VERIFY + ["--box", "0.3,0.5,-0.25,0.25,-0.25,0"], "--box", "metres?"),
    (VERIFY + ["--moves", "0"], "--moves 0", "1 or more"),
    (VERIFY + ["--n-poses", "0"], "--n-poses 0", "1 or more"),
    (VERIFY + ["--seed", "-1"], "--seed -1", "0 or more"),
    (VERIFY + ["--moves", str(10 ** 12)], "--moves", "at most"),
    (SOLVE + ["--sigma", "nan"], "--sigma nan", "not a finite number"),
    (SOLVE + ["--max-sigma-contact", "3000"], "--max-sigma-contact 3000", "micrometres?"),
    (["measure", "--camera", "{d}/cam.yaml", "--diameter", "25.4", "{d}/i.png",
      "--standoff-range", "0.03:2", "--out", "{d}/out.csv"], "--standoff-range", "metres?"),
    (["errormap", "--model", "tx60", "--result", "{d}/r.json", "--grid", "0"], "--grid 0",
     "2 or more"),
]


@pytest.mark.parametrize("argv, names, unit", SLIPS, ids=[" ".join(s[0][:1]) + " " + s[1]
                                                          for s in SLIPS])
def test_an_option_slip_is_one_line_before_any_work(tmp_path, capsys, argv, names, unit):
    for f in ("s.csv", "c.csv", "r.json", "t.json", "cam.yaml", "i.png"):
        (tmp_path / f).write_text("x\n")  # never read: the check comes first
    code = main([a.format(d=tmp_path) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert names in err[0] and unit in err[0], err[0]
    assert not (tmp_path / "out.csv").exists()


@pytest.fixture(scope="module")
def files(tmp_path_factory, noisy_campaign, noisy_result):
    from symcal.sim.truth import truth_to_json

    d = tmp_path_factory.mktemp("units")
    noisy_result.to_json(d / "r.json")
    truth_to_json(noisy_campaign[1], d / "t.json")
    campaign_to_csv(noisy_campaign[0], d / "c.csv")
    return d


@pytest.mark.parametrize("extra, needle", [
    (["--box", "5000,6000,5000,6000,5000,6000"], "no gauge move of 80-440 mm"),
    (["--plan-moves", "{d}/plan.csv", "--box", "3000,3100,3000,3100,0,100"],
     "within the reach of"),
])
def test_verify_a_box_out_of_reach_is_one_line(files, tmp_path, capsys, extra, needle):
    """Today: `ValueError: q must have 6 columns, got 0`, or a plan of 0 moves, exit 0."""
    argv = ["verify", "--result", str(files / "r.json")]
    if "--plan-moves" not in extra:
        argv += ["--truth", str(files / "t.json")]
    code = main(argv + [a.format(d=tmp_path) for a in extra] + ["--moves", "5",
                                                                 "--n-poses", "2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "plan.csv").exists()


def test_verify_readings_in_metres_are_named(files, tmp_path, capsys, model, noisy_campaign):
    """Today: gauge moves of 241.8 mm, exit 0."""
    from conftest import execute_verify_plan

    plan = tmp_path / "plan.csv"
    assert main(["verify", "--result", str(files / "r.json"), "--plan-moves", str(plan),
                 "--moves", "6", "--n-poses", "3"]) == 0
    true_p = model.with_deviations(noisy_campaign[1].deviations).nominal_vector()
    execute_verify_plan(plan, tmp_path / "mm.csv", Chain(model), true_p)
    lines = (tmp_path / "mm.csv").read_text().splitlines()
    header = next(x for x in lines if not x.startswith("#")).split(",")
    cols = [header.index(c) for c in ("measured_length", "measured_x", "measured_y",
                                      "measured_z")]
    for which, name in (([0], "gauge"), ([1, 2, 3], "configuration")):
        out = []
        for x in lines:
            f = x.split(",")
            if not x.startswith("#") and f != header:
                for c in (cols[k] for k in which):
                    if f[c]:
                        f[c] = repr(float(f[c]) / 1000.0)
            out.append(",".join(f))
        (tmp_path / "m.csv").write_text("\n".join(out) + "\n")
        capsys.readouterr()
        assert main(["verify", "--measured", str(tmp_path / "m.csv")]) == 2, name
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "metres?" in err[0] and "m.csv" in err[0], err
    assert main(["verify", "--measured", str(tmp_path / "mm.csv")]) == 0  # in mm: fine


def test_gauge_lengths_in_metres_name_the_likely_cause(files, tmp_path, capsys,
                                                       noisy_campaign):
    """Today: `poor fit` with no likely cause."""
    c = noisy_campaign[0]
    length = np.where(c.kind == "distance", c.length / 1000.0, c.length)
    from dataclasses import replace
    campaign_to_csv(replace(c, length=length), tmp_path / "m.csv")
    code = main(["solve", "--model", "tx60", "--data", str(tmp_path / "m.csv"), "--out",
                 str(tmp_path / "r.json"), "--quiet"])
    assert code == 1
    verdict = json.loads((tmp_path / "r.json").read_text())
    assert verdict["verdict"] == "poor fit"
    assert "distance lengths have a median of 0.1" in verdict["verdict_reason"]
    assert "metres?" in verdict["verdict_reason"]


def test_a_bound_against_the_data_is_not_calibrated(files, tmp_path, capsys, noisy_campaign):
    """Today: `--bound a2=-0.003:0.003` (metres) gives `calibrated` with a2 held at -0.003 mm
    (the truth: -0.298), and a warning that the data do not identify a2."""
    truth_a2 = noisy_campaign[1].deviations["a2"]
    run = ["solve", "--model", "tx60", "--data", str(files / "c.csv"), "--out",
           str(tmp_path / "r.json"), "--model-out", str(tmp_path / "cal.toml"), "--quiet"]
    assert main(run + ["--bound", "a2=-0.003:0.003"]) == 1
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["verdict"] == "poor fit" and r["parameters"]["a2"]["at_bound"]
    reason = r["verdict_reason"]
    assert "the bound a2 -0.003:0.003 mm holds a2" in reason and "metres?" in reason, reason
    held = float(reason.split("data put it (")[1].split()[0])
    assert abs(held - truth_a2) < 0.05  # where the data put a2: near the truth
    assert not (tmp_path / "cal.toml").exists()
    assert "not identified by the data" not in capsys.readouterr().err
    # a bound the truth respects, however tight, holds nothing against the data
    assert main(run + ["--bound", "a2=-0.5:0.5"]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["verdict"] == "calibrated"
