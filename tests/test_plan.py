"""Pose planning: the algebra against brute force and from-scratch recomputation, the CLI
end to end (plan -> analyze, plan -> simulated measurements -> solve), and bad input."""

import itertools
import json

import numpy as np
import pytest

from symcal.cli.main import main
from symcal.planning import design as D

SPHERES = "name,x,y,z\nS1,420,-200,-200\nS2,420,200,-200\nS3,500,0,-100\nS4,350,0,-300\n"
SMALL = ["--candidates", "16", "--pair-candidates", "60", "--random-draws", "5"]


def _random_blocks(rng, n=10, m=4, p=3, G=2):
    A = rng.normal(size=(n, 2, p))
    B = rng.normal(size=(n, 2, 3))
    group = np.arange(n) % G
    a = rng.normal(size=(m, p))
    return D.Blocks(A, B, group, a, G, [f"x{k}" for k in range(p)], np.ones(p))


def _schur_direct(blk, w, v):
    """The Schur complement the long way: full information matrix, then eliminate."""
    p, G = blk.p, blk.n_groups
    J = []
    for i in np.flatnonzero(w):
        row = np.zeros((2, p + 3 * G))
        row[:, :p] = blk.A[i]
        row[:, p + 3 * blk.group[i]: p + 3 * blk.group[i] + 3] = blk.B[i]
        J.append(row)
    for j in np.flatnonzero(v):
        row = np.zeros((1, p + 3 * G))
        row[0, :p] = blk.a[j]
        J.append(row)
    M = np.vstack(J).T @ np.vstack(J)
    M11, M12, M22 = M[:p, :p], M[:p, p:], M[p:, p:]
    return M11 - M12 @ np.linalg.pinv(M22) @ M12.T


def test_schur_and_rank2_updates_match_the_direct_computation():
    rng = np.random.default_rng(0)
    blk = _random_blocks(rng, n=12, m=5, p=4)
    w = np.zeros(12)
    w[:8] = 1
    v = np.zeros(5)
    v[:2] = 1
    d = D.design(blk, w, v)
    np.testing.assert_allclose(d.S, _schur_direct(blk, w, v), atol=1e-10)
    blk.Q = np.eye(4) + 0.1
    for crit in D.CRITERIA:
        base = D.criterion_value(d.S, crit, blk.Q)
        add = D._lowrank(blk, d, np.arange(8, 12), +1, crit, blk.Q)
        rem = D._lowrank(blk, d, np.arange(0, 8), -1, crit, blk.Q)
        for k, i in enumerate(range(8, 12)):
            t = w.copy()
            t[i] = 1
            want = D.criterion_value(_schur_direct(blk, t, v), crit, blk.Q) - base
            assert add[k] == pytest.approx(want, rel=1e-7, abs=1e-9), (crit, i)
        for k, i in enumerate(range(0, 8)):
            t = w.copy()
            t[i] = 0
            want = D.criterion_value(_schur_direct(blk, t, v), crit, blk.Q) - base
            assert rem[k] == pytest.approx(want, rel=1e-7, abs=1e-9), (crit, i)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_certified_bound_is_above_every_subset(seed):
    """Brute force over all C(10,4) x 4 designs: none beats the certified bound."""
    rng = np.random.default_rng(seed)
    blk = _random_blocks(rng)
    N, P = 4, 1
    w, v, info = D.relax(blk, N, P, polish=True)
    bound = info["bound"]
    best = -np.inf
    for pts in itertools.combinations(range(blk.n), N):
        for j in range(blk.m):
            sw = np.zeros(blk.n)
            sw[list(pts)] = 1
            sv = np.zeros(blk.m)
            sv[j] = 1
            best = max(best, D.criterion_value(_schur_direct(blk, sw, sv), "ds"))
    assert np.isfinite(best)
    assert best <= bound + 1e-9
    # the relaxed optimum is itself a relaxation of the best subset
    assert info["value"] >= best - 1e-6
    # and the bound is tight to the relaxed value (the Frank-Wolfe gap)
    assert bound - info["value"] < 0.05
    # the exchange's value is a real design's: never above the best subset
    rules = D.Rules()
    p0, v0 = D.round_design(blk, w, v, N, P, rules)
    _, _, x = D.exchange(blk, p0, v0, rules)
    assert x["value"] <= best + 1e-9


def test_lowrank_exchange_equals_the_exchange_from_scratch():
    rng = np.random.default_rng(5)
    blk = _random_blocks(rng, n=30, m=8, p=5, G=3)
    rules = D.Rules(min_per_group=2)
    w, v, _ = D.relax(blk, 10, 2, polish=False)
    p0, v0 = D.round_design(blk, w, v, 10, 2, rules)
    a = D.exchange(blk, p0, v0, rules)
    b = D.exchange_from_scratch(blk, p0, v0, rules)
    assert list(a[0]) == list(b[0]) and list(a[1]) == list(b[1])
    assert a[2]["value"] == pytest.approx(b[2]["value"], rel=1e-10)
    assert np.all(np.bincount(blk.group[a[0]], minlength=3) >= 2)


def test_order_rows_is_a_permutation_and_shortens_the_path():
    from symcal.planning.order import _path_length
    from symcal.planning.order import order_rows

    rng = np.random.default_rng(0)
    q = rng.uniform(-100, 100, (25, 6))
    r = order_rows(q)
    assert sorted(r) == list(range(25))
    assert _path_length(q[r]) < 0.65 * _path_length(q)
    # against the optimum by enumeration (8 poses, the path starts at pose 0)
    for seed in range(3):
        q8 = np.random.default_rng(seed).uniform(-100, 100, (8, 6))
        best = min(_path_length(q8[[0, *p]]) for p in itertools.permutations(range(1, 8)))
        r8 = order_rows(q8)
        assert r8[0] == 0 and sorted(r8) == list(range(8))
        assert _path_length(q8[r8]) <= 1.1 * best
    # 6 points on a line, shuffled, starting at 3: 3-4-5 then 2-1-0 (2 + 5 = 7) is optimal
    line = np.array([[k, 0, 0, 0, 0, 0] for k in (3, 0, 5, 1, 4, 2)], float)
    assert _path_length(line[order_rows(line)]) == pytest.approx(7.0)


@pytest.fixture(scope="module")
def plan_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    (d / "spheres.csv").write_text(SPHERES)
    rc = main(["plan", "--model", "tx60", "--spheres", str(d / "spheres.csv"), "--n-poses", "40",
               "--pairs", "8", "--out", str(d / "plan.csv"), "--report", str(d / "plan.json"),
               *SMALL])
    assert rc == 0
    return d


def test_plan_report_figures(plan_files):
    r = json.loads((plan_files / "plan.json").read_text())
    assert r["poses"] == 40 and r["pairs"] == 8
    assert sum(r["rows_per_sphere"].values()) == 40
    assert min(r["rows_per_sphere"].values()) >= 5
    assert min(r["rows_per_standoff_mm"].values()) >= 10  # 25% of 40
    assert r["value"] <= r["bound"] + 1e-9
    assert 0.9 <= r["efficiency"] <= 1.0
    # the plan beats random selections of the same size from the same candidates
    assert r["plan"]["ds"] > r["random_same_candidates"]["ds"]
    assert r["plan"]["worst_length_std_mm"] < r["random_same_candidates"]["worst_length_std_mm"]
    assert set(r["plan"]["observability"]) == {"O1", "O2", "O3", "O4", "O5"}


def test_plan_goes_through_analyze_unchanged(plan_files, capsys):
    capsys.readouterr()
    out = plan_files / "analysis.json"
    assert main(["analyze", "--model", "tx60", "--data", str(plan_files / "plan.csv"),
                 "--json", str(out)]) == 0
    a = json.loads(out.read_text())
    r = json.loads((plan_files / "plan.json").read_text())
    assert a["rank"] == 22
    # analyze's std (same sigma) equals the plan's prediction
    std = dict(zip(r["parameters"], r["plan"]["std"]))
    for name, s in a["std"].items():
        assert s == pytest.approx(std[name], rel=0.02), name


def test_plan_measured_then_solved(plan_files):
    d = plan_files
    assert main(["simulate", "--model", "tx60", "--from-plan", str(d / "plan.csv"),
                 "--out", str(d / "meas.csv"), "--truth", str(d / "truth.json"),
                 "--seed", "3"]) == 0
    assert main(["solve", "--model", "tx60", "--data", str(d / "meas.csv"),
                 "--out", str(d / "result.json")]) == 0
    res = json.loads((d / "result.json").read_text())
    truth = json.loads((d / "truth.json").read_text())
    assert res["verdict"] == "calibrated"
    for name, p in res["parameters"].items():
        err = p["deviation"] - truth["deviations"].get(name, 0.0)
        assert abs(err) < 4.5 * p["std"], (name, err, p["std"])


def test_augment_improves_an_existing_campaign(tmp_path):
    from symcal.sim.simulate import SimulationSettings, simulate_campaign
    from symcal.measurements.campaign_csv import campaign_to_csv
    from symcal.kinematics.model_toml import load_model

    m = load_model("tx60")
    spheres = ((420, -200, -200), (420, 200, -200), (500, 0, -100))
    c, _ = simulate_campaign(m, {}, SimulationSettings(spheres=spheres, poses_per_sphere=8,
                                                       n_pairs=3, sigma=0, sigma_z=0, seed=2))
    campaign_to_csv(c, tmp_path / "old.csv")
    assert main(["plan", "--model", "tx60", "--augment", str(tmp_path / "old.csv"), "--n-poses", "10",
                 "--pairs", "2", "--out", str(tmp_path / "add.csv"),
                 "--report", str(tmp_path / "add.json"), *SMALL]) == 0
    r = json.loads((tmp_path / "add.json").read_text())
    assert r["poses"] == 10 and r["pairs"] == 2
    assert r["plan"]["ds"] > r["before_augment"]["ds"]
    # better than adding 10 random rows and 2 random pairs
    assert r["plan"]["ds"] > r["random_same_candidates"]["ds"]


def test_sphere_placement_chooses_k(tmp_path):
    assert main(["plan", "--model", "tx60", "--sphere-grid", "350,500,-200,200,-200,150",
                 "--n-spheres", "3", "--n-poses", "30", "--pairs", "6",
                 "--out", str(tmp_path / "p.csv"), "--report", str(tmp_path / "p.json"),
                 *SMALL]) == 0
    r = json.loads((tmp_path / "p.json").read_text())
    assert len(r["spheres"]) == 3 and len(r["sphere_weights"]) == 6
    chosen = sorted(r["sphere_weights"], key=r["sphere_weights"].get)[-3:]
    assert sorted(chosen) == sorted(r["spheres"])


def _err(capsys):
    err = capsys.readouterr().err
    lines = [l for l in err.splitlines() if l.startswith("symcal: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("spheres, args, needles", [
    (SPHERES + "FAR,2000,0,-200\n", [], ["sphere FAR", "out of reach"]),
    (SPHERES, ["--n-poses", "12"], ["--n-poses 12", "minimum 20"]),
    (SPHERES, ["--standoffs", "150,2500"], ["stand-off 2500 mm"]),
    (SPHERES, ["--pairs", "0"], ["--pairs 0", "length scale"]),
    ("name,x,y,z\nS1,420,-200\n", [], ["spheres.csv", "line 2", "column 4"]),
    ("name,x,y,z\nS1,420,-2OO,-200\n", [], ["spheres.csv", "line 2", "column 3", "not a number"]),
    ("name,x,y\nS1,1,2\n", [], ["spheres.csv", "line 1", "name,x,y,z"]),
    ("name,x,y,z\nS1,0.42,-0.2,-0.2\n", [], ["spheres.csv", "metres?"]),
    (SPHERES, ["--standoffs", "0.15,0.2"], ["--standoffs 0.15,0.2", "metres?"]),
])
def test_bad_plan_input_is_one_line(tmp_path, capsys, spheres, args, needles):
    (tmp_path / "spheres.csv").write_text(spheres)
    out = tmp_path / "plan.csv"
    rc = main(["plan", "--model", "tx60", "--spheres", str(tmp_path / "spheres.csv"),
               "--out", str(out), *SMALL, *args])
    assert rc == 2
    line = _err(capsys)
    for n in needles:
        assert n in line, line
    assert not out.exists()


def test_failed_relaxation_falls_back_with_warnings(tmp_path, monkeypatch, capsys):
    """Clarabel and SCS both fail: the report says so; Frank-Wolfe (and then greedy) carry on."""
    import cvxpy

    def broken(self, *a, **k):
        raise cvxpy.error.SolverError(f"{k.get('solver')} broke")

    def broken_data(self, solver, *a, **k):  # SCS runs staged (symcal._interrupt.solve_conic)
        raise cvxpy.error.SolverError(f"{solver} broke")

    monkeypatch.setattr(cvxpy.Problem, "solve", broken)
    monkeypatch.setattr(cvxpy.Problem, "get_problem_data", broken_data)
    (tmp_path / "s.csv").write_text(SPHERES)
    assert main(["plan", "--model", "tx60", "--spheres", str(tmp_path / "s.csv"), "--n-poses", "30",
                 "--pairs", "6", "--out", str(tmp_path / "p.csv"),
                 "--report", str(tmp_path / "p.json"), *SMALL]) == 0
    r = json.loads((tmp_path / "p.json").read_text())
    text = " ".join(r["warnings"])
    assert "CLARABEL failed" in text and "SCS failed" in text and "Frank-Wolfe" in text
    assert r["value"] <= r["bound"] and r["efficiency"] > 0.85
    assert "CLARABEL failed" in capsys.readouterr().err
    # and when the relaxation itself is unusable, the greedy design is used
    real = D.relax
    monkeypatch.setattr(D, "relax", lambda *a, **k: (*real(*a, **k)[:2],
                                                      {"warnings": [], "value": -np.inf,
                                                       "bound": np.inf}))
    assert main(["plan", "--model", "tx60", "--spheres", str(tmp_path / "s.csv"), "--n-poses", "30",
                 "--pairs", "6", "--out", str(tmp_path / "g.csv"),
                 "--report", str(tmp_path / "g.json"), *SMALL]) == 0
    g = json.loads((tmp_path / "g.json").read_text())
    assert any("greedy" in w for w in g["warnings"])
    assert g["plan"]["ds"] > g["random_same_candidates"]["ds"]


def test_plan_at_a_calibration_looks_at_the_spheres_on_the_calibrated_robot(tmp_path):
    """--result / --calibrated: poses reached on the calibration (closed-form IK of the nominal
    model refined on the calibrated parameters), the information taken there."""
    from symcal.kinematics.chain import Chain
    from symcal.kinematics.model_toml import load_model
    from symcal.planning.candidates import CandidateSettings
    from symcal.planning.plan import PlanSettings, plan_campaign
    from symcal.sim.truth import paper_deviations

    m = load_model("tx60")
    devs = paper_deviations()
    spheres = {"S1": np.array([420.0, -200, -200]), "S2": np.array([420.0, 200, -200]),
               "S3": np.array([500.0, 0, -100]), "S4": np.array([350.0, 0, -300])}
    plan = plan_campaign(m, spheres, PlanSettings(24, 4, random_draws=0),
                         CandidateSettings(views_per_sphere=10, pair_views=30), deviations=devs)
    c = plan.campaign
    p_cal = m.with_deviations(devs).nominal_vector()
    T = Chain(m).tool_pose(c.q, p_cal)
    P = np.einsum("nij,nj->ni", T[:, :3, :3], c.xyz) + T[:, :3, 3]
    pts = c.kind == "point"
    want = np.array([spheres[g] for g in c.group[pts]])
    assert np.abs(P[pts] - want).max() < 1e-6
    # on the nominal model the same joint angles miss the spheres by the calibration's size
    Tn = Chain(m).tool_pose(c.q)
    Pn = np.einsum("nij,nj->ni", Tn[:, :3, :3], c.xyz) + Tn[:, :3, 3]
    assert np.abs(Pn[pts] - want).max() > 0.1
    for a, b in c.distance_pairs:
        assert np.linalg.norm(P[a] - P[b]) == pytest.approx(c.length[a], abs=1e-6)
    assert plan.report["at"] == "calibrated"
