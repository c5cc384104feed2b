import json

import pytest

from symcal.cli.main import main
from symcal.kinematics.model_toml import model_from_toml


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--model", "tx60", "--out", str(d / "c.csv"),
                 "--truth", str(d / "t.json"), "--seed", "4"]) == 0
    return d


def test_simulate_is_deterministic(sim, tmp_path):
    assert main(["simulate", "--model", "tx60", "--out", str(tmp_path / "c.csv"),
                 "--truth", str(tmp_path / "t.json"), "--seed", "4"]) == 0
    assert (tmp_path / "c.csv").read_bytes() == (sim / "c.csv").read_bytes()
    assert (tmp_path / "t.json").read_bytes() == (sim / "t.json").read_bytes()
    main(["simulate", "--model", "tx60", "--out", str(tmp_path / "c5.csv"),
          "--truth", str(tmp_path / "t5.json"), "--seed", "5"])
    assert (tmp_path / "c5.csv").read_bytes() != (sim / "c.csv").read_bytes()


def test_simulate_options(tmp_path):
    assert main(["simulate", "--model", "tx60", "--out", str(tmp_path / "c.csv"),
                 "--truth", str(tmp_path / "t.json"), "--spheres", "2", "--poses-per-sphere",
                 "10", "--pairs", "3", "--standoffs", "120,160,200", "--sigma", "0",
                 "--sigma-z", "0", "--deviations", "random", "--seed", "9"]) == 0
    lines = (tmp_path / "c.csv").read_text().splitlines()
    assert len(lines) == 1 + 20 + 6
    truth = json.loads((tmp_path / "t.json").read_text())
    assert set(truth["spheres"]) == {"S1", "S2"} and len(truth["deviations"]) == 22
    z = sorted({round(float(l.split(",")[10]), 6) for l in lines[1:21]})
    assert z == [120.0, 160.0, 200.0]


def test_solve_verify_and_model_out(sim, tmp_path, capsys):
    out, mod = tmp_path / "r.json", tmp_path / "cal.toml"
    code = main(["solve", "--model", "models/tx60.toml", "--data", str(sim / "c.csv"),
                 "--out", str(out), "--model-out", str(mod), "--bound", "a2=-3:3",
                 "--plot", str(tmp_path / "solve.png")])
    assert code == 0
    assert (tmp_path / "solve.png").read_bytes()[:4] == b"\x89PNG"
    r = json.loads(out.read_text())
    assert list(r)[:2] == ["success", "status"] and r["success"] is True
    p = r["parameters"]["a2"]
    assert (p["lower"], p["upper"]) == (-3.0, 3.0) and p["unit"] == "mm"
    assert set(r["parameters"]["theta2"]) >= {"nominal", "identified", "deviation", "std",
                                              "lower", "upper", "at_bound", "unit"}
    assert set(r["spheres"]) == {"S1", "S2", "S3", "S4"}
    assert r["analysis"]["rank"] == 22
    cal = model_from_toml(mod)
    assert abs(cal.value("a2") - p["identified"]) < 1e-12
    capsys.readouterr()
    assert main(["verify", "--model", "tx60", "--result", str(out), "--truth",
                 str(sim / "t.json"), "--json", str(tmp_path / "v.json"),
                 "--plot", str(tmp_path / "v.png")]) == 0
    assert (tmp_path / "v.png").read_bytes()[:4] == b"\x89PNG"
    text = capsys.readouterr().out
    assert "gauge moves mean" in text and "configuration scatter mean" in text
    v = json.loads((tmp_path / "v.json").read_text())
    assert v["before"]["gauge"]["mean_mm"] > 10 * v["after"]["gauge"]["mean_mm"]


def test_not_converged_exit_1_with_success_false(sim, tmp_path, monkeypatch):
    import symcal.fit.identify as ident
    monkeypatch.setitem(ident.DEFAULT_IPOPT, "max_iter", 1)
    out = tmp_path / "r.json"
    code = main(["solve", "--model", "tx60", "--data", str(sim / "c.csv"), "--out", str(out),
                 "--model-out", str(tmp_path / "m.toml"), "--quiet"])
    assert code == 1
    r = json.loads(out.read_text())
    assert r["success"] is False and r["status"] == "Maximum_Iterations_Exceeded"
    assert not (tmp_path / "m.toml").exists()


@pytest.mark.parametrize("argv, match", [
    (["solve", "--model", "nosuch.toml", "--data", "x.csv", "--out", "r.json"], "no such file"),
    (["solve", "--model", "tx60", "--data", "SIM/c.csv", "--out", "r.json", "--bound", "a2=1:2"],
     "LOWER <= 0 <= UPPER"),
    (["solve", "--model", "tx60", "--data", "SIM/c.csv", "--out", "SIM/c.csv"], "same file"),
    (["simulate", "--model", "tx60", "--out", "c.csv", "--truth", "t.json", "--standoffs", "a,b"],
     "--standoffs"),
    (["simulate", "--model", "tx60", "--out", "c.csv", "--truth", "t.json", "--deviations",
      "nosuch.json"], "no such file"),
])
def test_cli_user_errors(sim, tmp_path, capsys, monkeypatch, argv, match):
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("SIM", str(sim)) for a in argv]
    before = (sim / "c.csv").read_bytes()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and err.count("\n") == 1
    assert (sim / "c.csv").read_bytes() == before
    assert not (tmp_path / "r.json").exists()


def test_demo(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "d")]) == 0
    text = capsys.readouterr().out
    assert "error/std" in text and "configuration scatter" in text
    for f in ("campaign.csv", "truth.json", "result.json", "verify.json", "tx60-calibrated.toml"):
        assert (tmp_path / "d" / f).exists(), f
    v = json.loads((tmp_path / "d" / "verify.json").read_text())
    # The acceptance figures of the core pipeline, on the demo campaign.
    assert v["after"]["gauge"]["mean_mm"] <= 0.03
    assert v["after"]["configuration"]["mean_mm"] <= 0.03
    assert v["before"]["gauge"]["mean_mm"] > 0.3


def test_a_folder_where_a_file_is_read_is_one_line(tmp_path, capsys):
    """--bounds FOLDER gave an IsADirectoryError traceback."""
    (tmp_path / "d").mkdir()
    assert main(["solve", "--model", "tx60", "--data", str(tmp_path / "d"), "--out",
                 str(tmp_path / "r.json")]) == 2
    assert main(["solve", "--model", "tx60", "--data", str(tmp_path / "c.csv"), "--bounds",
                 str(tmp_path / "d"), "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == f"symcal: error: --bounds {tmp_path / 'd'} is a folder: give a file"
    assert main(["solve", "--model", "", "--data", str(tmp_path / "c.csv"), "--out",
                 str(tmp_path / "r.json")]) == 2  # said: --model . is a folder
    assert capsys.readouterr().err.strip() == "symcal: error: --model is empty: give a file name"


def test_an_image_given_twice_is_refused(tmp_path, capsys):
    """camera calibrate with one view twice said '3 of 4 views used', exit 0."""
    from symcal.sim.examples import write_examples

    write_examples(tmp_path, 0)
    views = sorted(str(p) for p in (tmp_path / "board").glob("*.png"))[:3]
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:25", views[0], *views,
                 "--out", str(tmp_path / "cam.yaml")]) == 2
    assert capsys.readouterr().err.strip() == (f"symcal: error: IMAGES: {views[0]} is given "
                                               "twice")
    assert not (tmp_path / "cam.yaml").exists()


def test_demo_writes_its_report_into_the_folder_it_makes(tmp_path):
    """demo --out D --report D/report.html was refused: 'the folder D does not exist'."""
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--report", str(out / "report.html")]) == 0
    assert (out / "report.html").stat().st_size > 10000 and (out / "result.json").exists()
    assert main(["demo", "--out", str(tmp_path / "a"), "--report",
                 str(tmp_path / "b" / "r.html")]) == 2  # another missing folder: still refused
