"""ISO 9283 figures on hand-made cases with known answers, and against plain numpy."""

import csv

import numpy as np
import pytest

from symcal.use import iso9283 as iso


def test_pose_accuracy_and_repeatability_by_hand():
    # Four cycles at the corners of a 2 x 2 square in z = 1 around (1, 1, 1); commanded origin.
    P = np.array([[0, 0, 1], [2, 0, 1], [0, 2, 1], [2, 2, 1]], float)
    assert iso.pose_accuracy([0, 0, 0], P) == pytest.approx(np.sqrt(3.0), abs=1e-12)
    # every l_j = sqrt(2): S_l = 0, RP = sqrt(2)
    assert iso.pose_repeatability(P) == pytest.approx(np.sqrt(2.0), abs=1e-12)
    # two cycles 3 mm apart: barycentre between them, l = (1.5, 1.5), S_l = 0
    assert iso.pose_repeatability([[0, 0, 0], [0, 0, 3]]) == pytest.approx(1.5, abs=1e-12)
    assert iso.pose_repeatability([[1, 2, 3]]) is None


def test_repeatability_with_unequal_distances_by_hand():
    # Cycles at x = 0, 0, 0, 4 on a line: barycentre x = 1, l = (1, 1, 1, 3),
    # l_bar = 1.5, S_l = sqrt(((0.25 * 3) + 2.25) / 3) = 1, RP = 1.5 + 3 = 4.5.
    P = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [4, 0, 0]], float)
    assert iso.pose_repeatability(P) == pytest.approx(4.5, abs=1e-12)


def test_distance_accuracy_and_repeatability_by_hand():
    assert iso.distance_accuracy(100.0, [100.1, 100.3]) == pytest.approx(0.2, abs=1e-12)
    assert iso.distance_accuracy(100.0, [99.5]) == pytest.approx(-0.5, abs=1e-12)
    # D = 1, 2, 3: S_D = 1, RD = 3
    assert iso.distance_repeatability([1.0, 2.0, 3.0]) == pytest.approx(3.0, abs=1e-12)
    assert iso.distance_repeatability([5.0]) is None


def test_multi_directional_variation_by_hand():
    # Barycentres (0,0,0), (3,0,0), (0,4,0): the largest distance is 5.
    paths = [np.array([[-1, 0, 0], [1, 0, 0]]), np.array([[3, 0, 0]]),
             np.array([[0, 4, 1], [0, 4, -1]])]
    assert iso.multi_directional_variation(paths) == pytest.approx(5.0, abs=1e-12)
    assert iso.multi_directional_variation(paths[:1]) is None


def test_figures_agree_with_plain_numpy_to_1e9():
    rng = np.random.default_rng(4)
    c = rng.uniform(-500, 500, 3)
    P = c + rng.normal(0, 0.05, (30, 3)) + 0.02
    bar = P.sum(axis=0) / len(P)
    ap = np.sqrt(((bar - c) ** 2).sum())
    l = np.sqrt(((P - bar) ** 2).sum(axis=1))
    rp = l.mean() + 3 * np.sqrt(((l - l.mean()) ** 2).sum() / (len(l) - 1))
    assert abs(iso.pose_accuracy(c, P) - ap) <= 1e-9
    assert abs(iso.pose_repeatability(P) - rp) <= 1e-9
    D = 250.0 + rng.normal(0.01, 0.004, 30)
    assert abs(iso.distance_accuracy(250.0, D) - (D.sum() / 30 - 250.0)) <= 1e-9
    sd = np.sqrt(((D - D.mean()) ** 2).sum() / 29)
    assert abs(iso.distance_repeatability(D) - 3 * sd) <= 1e-9


def test_simulated_verify_carries_iso_figures(model):
    """verify --truth: AD equals the executed-minus-commanded error; vAP and AP from FK."""
    from symcal.kinematics.chain import Chain
    from symcal.use.verify import VerifySettings, plan_configurations, verify_parameters

    p_true = model.with_deviations({"a2": 0.3, "theta3": 0.02, "d4": -0.2}).nominal_vector()
    s = VerifySettings(n_moves=8, n_poses=3)
    v = verify_parameters(model, model.nominal_vector(), p_true, s)
    g = v["gauge"]["iso9283"]
    assert np.allclose(g["AD_mm"], v["gauge"]["errors_mm"], atol=1e-12)
    assert g["RD"]["n"] == 0 and g["cycles"] == 1
    poses = plan_configurations(model, model.nominal_vector(), s)
    chain = Chain(model)
    for k, pose in enumerate(poses):
        P = chain.tool_pose(pose["q"], p_true)[:, :3, 3]
        vap = max(np.linalg.norm(a - b) for a in P for b in P)
        assert abs(v["configuration"]["iso9283"]["vAP_mm"][k] - vap) <= 1e-9
        ap = np.linalg.norm(P.mean(axis=0) - pose["T"][:3, 3])
        assert abs(v["configuration"]["iso9283"]["AP_mm"][k] - ap) <= 1e-9


def test_measured_plan_with_cycles_gives_repeatabilities(tmp_path, model):
    """--plan-moves --cycles 3, readings filled in from FK plus known noise, --measured."""
    from symcal.cli.main import main
    from symcal.kinematics.chain import Chain
    from symcal.fit.identify import Identification, SolveOptions
    from symcal.sim.simulate import SimulationSettings, simulate_campaign

    campaign, truth = simulate_campaign(model, None, SimulationSettings(seed=2))
    result = Identification(model, campaign).solve(SolveOptions())
    result.to_json(tmp_path / "r.json")
    plan = tmp_path / "plan.csv"
    assert main(["verify", "--model", "tx60", "--result", str(tmp_path / "r.json"),
                 "--plan-moves", str(plan), "--cycles", "3", "--moves", "4",
                 "--n-poses", "2"]) == 0
    lines = plan.read_text().splitlines()
    comments = [l for l in lines if l.startswith("#")]
    rows = list(csv.reader([l for l in lines if not l.startswith("#")]))
    header, body = rows[0], rows[1:]
    at = {c: header.index(c) for c in header}
    chain, p_true = Chain(model), model.with_deviations(truth.deviations).nominal_vector()
    rng = np.random.default_rng(1)
    start = {}
    for r in body:
        q = np.array([[float(r[at[f"q{i}"]]) for i in range(1, 7)]])
        P = chain.tool_pose(q, p_true)[0, :3, 3] + rng.normal(0, 0.01, 3)
        key = (r[at["model"]], r[at["id"]], r[at["cycle"]])
        if r[at["protocol"]] == "gauge":
            if r[at["point"]] == "start":
                start[key] = P
            else:
                r[at["measured_length"]] = repr(float(np.linalg.norm(P - start[key])))
        else:
            for c, v in zip(("measured_x", "measured_y", "measured_z"), P):
                r[at[c]] = repr(float(v))
    with open(plan, "w", newline="") as fh:
        fh.write("\n".join(comments) + "\n")
        csv.writer(fh, lineterminator="\n").writerows([header, *body])
    out = tmp_path / "v.json"
    assert main(["verify", "--measured", str(plan), "--base-frame", "--json", str(out)]) == 0
    import json
    v = json.loads(out.read_text())
    for side in ("before", "after"):
        g, c = v[side]["gauge"]["iso9283"], v[side]["configuration"]["iso9283"]
        assert g["cycles"] == 3 and g["RD"]["n"] == 4 and c["RP"]["n"] == 2
        # noise 0.01 mm per axis: RD and RP of the order of 3 x 0.01 x sqrt(2) and 0.05
        assert 0.0 < g["RD"]["max"] < 0.15 and 0.0 < c["RP"]["max"] < 0.15
        assert c["AP"]["n"] == 2
    # the calibrated model's pose accuracy is far better than the nominal's
    assert v["after"]["configuration"]["iso9283"]["AP"]["mean"] < \
        0.2 * v["before"]["configuration"]["iso9283"]["AP"]["mean"]
