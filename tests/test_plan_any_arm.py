"""Planning for any arm: camera and contact plans for the Panda, the iiwa 14 and the Gen3 lite.

Every planned row is reached (the forward kinematics puts the camera on the
sphere's axis at the stand-off, or the ball at the socket centre, to 1e-6 mm)
inside the joint limits; the plan identifies every parameter; measured on a
true robot it calibrates, every parameter within 4.5 std of the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from symcal.analysis.identifiability import analyze_campaign
from symcal.analysis.selection import select_identified
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.chain import Chain
from symcal.planning.candidates import CandidateSettings
from symcal.planning.contact import ContactSettings, parse_spacings, plan_contact
from symcal.planning.plan import PlanSettings, plan_campaign
from symcal.sim.simulate import contact_measurements_for_plan, measurements_for_plan
from symcal.sim.truth import random_deviations

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
pytestmark = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")
ARMS = ("panda", "iiwa14", "gen3lite")
SOCKETS = {"A0": (400.0, -175.0, 100.0), "A1": (400.0, -125.0, 100.0),
           "B0": (400.0, 125.0, 100.0), "B1": (400.0, 175.0, 100.0)}
SPHERES = {"S1": (400.0, -200.0, 0.0), "S2": (400.0, 200.0, 0.0), "S3": (550.0, 0.0, 0.0),
           "S4": (300.0, 0.0, 0.0)}


def _arm(name):
    from symcal.robots.urdf import model_from_urdf

    model, _ = select_identified(model_from_urdf(MUKCA / "urdf" / f"{name}.urdf", "ball_link")[0])
    return model


def _within_truth(model, result, truth, k=4.5):
    dev, std = result.deviations(), result.std()
    z = {n: (dev[n] - truth.get(n, 0.0)) / std[n] for n in model.identified}
    worst = max(z, key=lambda n: abs(z[n]))
    assert abs(z[worst]) <= k, (worst, z[worst])


def _inside_limits(model, q, margin=0.0):
    lim = model.limits
    assert np.all(q >= lim[:, 0] + margin - 1e-9) and np.all(q <= lim[:, 1] - margin + 1e-9)


@pytest.mark.parametrize("arm", ARMS)
def test_contact_plan_for_any_arm_reaches_identifies_and_calibrates(arm):
    model = _arm(arm)
    spacings = parse_spacings("A0~A1:50,B0~B1:50", SOCKETS)
    plan = plan_contact(model, SOCKETS, spacings, 30, ContactSettings(candidates=150,
                                                                       random_draws=0))
    c = plan.campaign
    rows = c.kind == "contact"
    ball = Chain(model).tool_pose(c.q[rows])[:, :3, 3]
    centre = np.array([SOCKETS[g] for g in c.group[rows]])
    assert np.abs(ball - centre).max() <= 1e-6
    _inside_limits(model, c.q[rows], margin=5.0)
    assert min(plan.report["rows_per_socket"].values()) >= 5
    assert plan.report["efficiency"] >= 0.9
    a = analyze_campaign(model, c)
    # a weak parameter (kept for the real arm) is seen by no row at the nominal: the prior
    # holds it, in the plan as in the solve (the iiwa 14's ball on its last axis: a6)
    held = plan.report["held_by_prior"]
    assert held["directions"] == 0 if arm == "panda" else set(held["parameters"]) <= set(
        model.identified)
    assert a["rank"] == len(model.identified) - held["directions"]
    truth = random_deviations(model, np.random.default_rng(11))
    meas, t = contact_measurements_for_plan(model, c, truth, 0.05, np.random.default_rng(12))
    # the recorded angles seat the true ball in the true socket (to the seating noise)
    true_ball = Chain(model.with_deviations(truth)).tool_pose(meas.q[rows])[:, :3, 3]
    sock = np.array([t.spheres[g] for g in c.group[rows]])
    assert np.sqrt(np.mean((true_ball - sock) ** 2)) == pytest.approx(0.05, rel=0.3)
    r = Identification(model, meas).solve(SolveOptions())
    assert r.verdict == "calibrated", r.verdict_reason
    _within_truth(model, r, truth)


@pytest.mark.parametrize("arm", ARMS)
def test_camera_plan_for_any_arm_reaches_identifies_and_calibrates(arm):
    model = _arm(arm)
    n = model.n_joints
    # a camera does not see the tool's offset along its own optical axis
    model = model.with_identified([p for p in model.identified if p != f"d{n + 1}"])
    spheres = {k: np.array(v) for k, v in SPHERES.items()}
    plan = plan_campaign(model, spheres, PlanSettings(40, 8, random_draws=0),
                         CandidateSettings(views_per_sphere=20))
    assert plan.report["candidates"]["ik"].startswith("numerical")
    c = plan.campaign
    T = Chain(model).tool_pose(c.q)
    pts = c.kind == "point"
    C = np.array([spheres[g] for g in c.group[pts]])
    seen = np.einsum("nji,nj->ni", T[pts, :3, :3], C - T[pts, :3, 3])  # sphere in the camera
    assert np.abs(seen - c.xyz[pts]).max() <= 1e-6  # (0, 0, stand-off)
    _inside_limits(model, c.q)
    assert analyze_campaign(model, c)["rank"] == len(model.identified)
    truth = random_deviations(model, np.random.default_rng(21))
    meas, _ = measurements_for_plan(model, c, truth, 0.02, 0.05, np.random.default_rng(22))
    r = Identification(model, meas).solve(SolveOptions())
    assert r.verdict == "calibrated", r.verdict_reason
    _within_truth(model, r, truth)


def test_self_motion_solutions_are_distinct_and_exact():
    from symcal.kinematics.numik import SelfMotionIK

    model = _arm("panda")
    chain = Chain(model)
    rng = np.random.default_rng(0)
    lim = model.limits
    mid, half = lim.mean(axis=1), 0.5 * (lim[:, 1] - lim[:, 0])
    T = chain.tool_pose(mid + 0.6 * half * rng.uniform(-1, 1, (20, 7)))
    res = SelfMotionIK(chain).solve(T)
    assert res.ok.any(axis=1).mean() >= 0.9  # (a start that has not converged in 25 steps
    # is dropped: a target may go without, the planner draws many)
    assert res.ok.sum(axis=1).mean() >= 3  # a redundant arm: several configurations per frame
    q = res.q[res.ok]
    assert np.abs(chain.tool_pose(q)[:, :3, 3] - np.repeat(T, res.ok.sum(1), 0)[:, :3, 3]).max() < 1e-6
    assert res.rotation_error[res.ok].max() < 1e-8  # never a half-turned frame
    for i in range(len(T)):
        Qi = res.q[i][res.ok[i]]
        if len(Qi) < 2:
            continue
        d = np.linalg.norm(Qi[:, None] - Qi[None], axis=2) + 1e9 * np.eye(len(Qi))
        assert d.min() >= 5.0 - 1e-9
    _inside_limits(model, q, margin=5.0)


def test_contact_plan_carries_more_than_twice_as_many_random_rows():
    """The acceptance figure, small: 40 planned rows against random 80-row campaigns from the
    same candidates (median of 20), and the D-efficiency against the certified bound."""
    model = _arm("panda")
    plan = plan_contact(model, SOCKETS, parse_spacings("A0~A1:50,B0~B1:50", SOCKETS), 40,
                        ContactSettings(candidates=250, random_draws=20))
    r = plan.report
    assert r["value"] >= r["random_twice_the_rows"]["median"]
    assert r["value"] <= r["bound"] + 1e-9
    assert r["efficiency"] >= 0.95


@pytest.mark.parametrize("args, needles", [
    (["--spacings", "A0~A1:50"], ["--rows N"]),
    (["--rows", "30"], ["--spacings", "length scale"]),
    (["--rows", "30", "--spacings", "A0~A9:50"], ["no socket 'A9'"]),
    (["--rows", "30", "--spacings", "A0~A1:0.05"], ["metres?"]),
    (["--rows", "30", "--spacings", "A0~B0:50"], ["300.0 mm apart"]),
    (["--rows", "10", "--spacings", "A0~A1:50"], ["--rows 10", "minimum 20"]),
    (["--rows", "30", "--spacings", "A0~A1:50", "--candidates", "5"], ["--rows 30",
                                                                          "only 20 candidate"]),
])
def test_bad_contact_plan_input_is_one_line(tmp_path, capsys, args, needles):
    from symcal.cli.main import main
    from symcal.kinematics.model_toml import model_to_toml

    model_to_toml(_arm("panda"), tmp_path / "panda.toml")
    (tmp_path / "sockets.csv").write_text(
        "name,x,y,z\n" + "".join(f"{k},{x},{y},{z}\n" for k, (x, y, z) in SOCKETS.items()))
    code = main(["plan", "--model", str(tmp_path / "panda.toml"), "--kind", "contact",
                 "--sockets", str(tmp_path / "sockets.csv"), *args,
                 "--out", str(tmp_path / "p.csv"), "--quiet"])
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("symcal: error:")]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]
    assert not (tmp_path / "p.csv").exists()


def test_a_socket_out_of_reach_is_named(tmp_path, capsys):
    from symcal.cli.main import main
    from symcal.kinematics.model_toml import model_to_toml

    model_to_toml(_arm("panda"), tmp_path / "panda.toml")
    (tmp_path / "sockets.csv").write_text("name,x,y,z\nA0,400,-25,100\nA1,400,25,100\n"
                                          "FAR,2500,0,100\nF2,2500,50,100\n")
    code = main(["plan", "--model", str(tmp_path / "panda.toml"), "--kind", "contact",
                 "--sockets", str(tmp_path / "sockets.csv"), "--rows", "30", "--spacings",
                 "A0~A1:50,FAR~F2:50", "--candidates", "40", "--out", str(tmp_path / "p.csv"),
                 "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "socket FAR is out of reach" in err and "Traceback" not in err, err
    assert not (tmp_path / "p.csv").exists()


def test_verify_on_the_panda_plan_and_measured_reproduce_truth(tmp_path):
    """The truth plays the real Panda: it executes the planned joints of verify --plan-moves,
    its readings go through verify --measured, and the gauge-move and configuration figures
    equal verify --truth's to 1e-6 mm."""
    import json

    from conftest import execute_verify_plan
    from symcal.cli.main import main
    from symcal.kinematics.model_toml import model_to_toml
    from symcal.sim.truth import truth_to_json

    model = _arm("panda")
    model_to_toml(model, tmp_path / "panda.toml")
    plan = plan_contact(model, SOCKETS, parse_spacings("A0~A1:50,B0~B1:50", SOCKETS), 30,
                        ContactSettings(candidates=120, random_draws=0))
    truth = random_deviations(model, np.random.default_rng(31))
    meas, t = contact_measurements_for_plan(model, plan.campaign, truth, 0.05,
                                            np.random.default_rng(32))
    truth_to_json(t, tmp_path / "truth.json")
    Identification(model, meas).solve(SolveOptions()).to_json(tmp_path / "r.json")
    m_, r_, pl = (str(tmp_path / f) for f in ("panda.toml", "r.json", "plan.csv"))
    common = ["--moves", "12", "--n-poses", "4"]
    assert main(["verify", "--model", m_, "--result", r_, "--plan-moves", pl, *common]) == 0
    true_p = model.with_deviations(truth).nominal_vector()
    branches = execute_verify_plan(pl, tmp_path / "measured.csv", Chain(model), true_p)
    assert len(branches) >= 2  # the configuration test spreads over the self-motion
    assert main(["verify", "--measured", str(tmp_path / "measured.csv"), "--json",
                 str(tmp_path / "m.json")]) == 0
    assert main(["verify", "--model", m_, "--result", r_, "--truth", str(tmp_path / "truth.json"),
                 *common, "--json", str(tmp_path / "t.json")]) == 0
    m, tt = (json.loads((tmp_path / f).read_text()) for f in ("m.json", "t.json"))
    for side in ("before", "after"):
        for proto in ("gauge", "configuration"):
            for stat in ("mean_mm", "max_mm"):
                assert abs(m[side][proto][stat] - tt[side][proto][stat]) <= 1e-6
    assert tt["after"]["gauge"]["mean_mm"] < 0.5 * tt["before"]["gauge"]["mean_mm"]
