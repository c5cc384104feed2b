"""The identified set of an imported arm: chosen for the real arm, checked against the richer
set, ``auto``'s candidates identifiable, and no prior width collapsing silently."""

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

from symcal.analysis.nongeometric import _dropped_text, _undetermined
from symcal.analysis.richer import check_richer
from symcal.analysis.selection import _keep, select_identified, synthetic_contact_campaign
from symcal.cli._report import _collapsed_text
from symcal.fit.identify import Identification, SolveOptions
from symcal.fit.result import Result
from symcal.robots.urdf import model_from_urdf
from symcal.use.evaluate import evaluate_contacts, split_campaign

HERE = Path(__file__).resolve().parent
XARM = HERE / "data" / "urdf" / "xarm7_like.urdf"
MUKCA = HERE.parents[1] / "shared" / "data" / "mukca"
needs_data = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")


@pytest.fixture(scope="module")
def study():
    sys.path.insert(0, str(HERE.parent / "studies"))
    try:
        yield importlib.import_module("generic_selection")
    finally:
        sys.path.remove(str(HERE.parent / "studies"))


def test_weak_parameters_are_kept(study, tmp_path):
    """xArm7-like, ball on axis 7: d6 is redundant only at the exact nominal (kept, weak);
    theta1 and d1 (free sockets) are redundant at every geometry (left out)."""
    nominal, _, _ = study.arm_urdfs(XARM, "link7", tmp_path, 0)
    full, _ = model_from_urdf(nominal, study.BALL)
    generic, b = select_identified(full)
    drawing, b0 = select_identified(full, n_generic=0)
    assert "d6" in b["weak"] and "d6" in generic.identified and "d6" not in drawing.identified
    assert "alpha6" in b["weak"]["d6"]  # what it is confused with at the nominal
    assert {"theta1", "d1"} <= set(b["redundant"]) and {"theta1", "d1"}.isdisjoint(
        generic.identified)
    assert set(generic.identified) == set(drawing.identified) | set(b["weak"])
    assert generic.prior["d6"] == pytest.approx(full.prior["d6"])  # the prior holds it


def _puma():
    try:
        import rtbdata  # noqa: F401
    except ImportError:
        return None
    from generic_selection import rtb_urdf  # the study module is on the path by then

    return rtb_urdf("unimation_puma560_description/urdf/puma560_robot.urdf")


@pytest.mark.parametrize("arm", ["xarm7_like", "puma560"])
def test_independent_truth_held_out_consistency(study, tmp_path, arm):
    """Truth made by another engine (the URDF perturbed, yourdfpy's FK, a numerical IK on
    it): the fitted model's held-out consistency within 10% of the truth's own (the noise).
    The xArm7-like arm (perpendicular intersecting axes, the ball on axis 7) and the Puma
    560 of rtb-data (a spherical wrist, parallel shoulder axes, the ball on axis 6)."""
    urdf, flange = (XARM, "link7") if arm == "xarm7_like" else (_puma(), None)
    if urdf is None:
        pytest.skip("rtb-data is not installed")
    nominal, truth, joints = study.arm_urdfs(urdf, flange, tmp_path, 3)
    full, ch = model_from_urdf(nominal, study.BALL)
    fk = study.YourdfpyFK(truth, joints, ch.base)
    campaign = study.independent_campaign(fk, full.limits, 3, rows=30)
    model, _ = select_identified(full)
    train, test = split_campaign(campaign, 0.7, 0)
    r = Identification(model, train).solve(SolveOptions())
    rows = np.flatnonzero(test.kind == "contact")
    truth_c = study.consistency(np.array([fk(np.radians(q)) for q in test.q[rows]]),
                                test.group[rows])
    ours = evaluate_contacts(model.with_deviations(r.deviations()), test)["consistency_rms_mm"]
    nominal_c = evaluate_contacts(full, test)["consistency_rms_mm"]
    assert r.verdict == "calibrated"
    assert ours <= 1.10 * truth_c, (ours, truth_c)
    assert nominal_c > 10 * truth_c  # the truth is far from the drawing


@needs_data
def test_a_missing_parameter_is_not_hidden_by_the_sigma():
    """A model that misses alpha3 (truth 0.8 deg) fits 'calibrated' with an estimated sigma
    20x the noise; the richer set wins by the evidence, is chosen, and fits to the noise.
    With the parameter there, the identified set stands (nothing to add)."""
    full, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    model, _ = select_identified(full, n_generic=0)
    rng = np.random.default_rng(1)
    devs = {n: rng.normal(0, model.prior.get(n, 2.0)) for n in model.identified}
    devs["alpha3"] = 0.8
    true = model.with_deviations(devs)
    c = synthetic_contact_campaign(true, n_positions=3, rows=20, seed=4, sigma=0.03)
    test = synthetic_contact_campaign(true, n_positions=2, rows=15, seed=5)
    poor = _keep(model, [n for n in model.identified if n != "alpha3"])
    r = Identification(poor, c).solve(SolveOptions())
    assert r.solver["sigma_contact_mm"] > 0.3  # the sigma has absorbed the model error
    m2, r2 = check_richer(poor, c, SolveOptions(), r)
    info = r2.solver["selection"]
    assert "alpha3" in m2.identified and info["log_evidence_gain"] > 100
    assert info["missing"][0].startswith("alpha3") and r2.verdict == "calibrated"
    e = evaluate_contacts(m2.with_deviations(r2.deviations()), test)["consistency_rms_mm"]
    assert e < 0.05 and abs(r2.deviations()["alpha3"] - 0.8) < 0.05


def _result(params):
    return Result(success=True, status="Solve_Succeeded", verdict="calibrated", spheres={},
                  residuals={},
                  parameters={n: {"nominal": 0.0, "identified": d, "deviation": d, "std": s,
                                  "unit": "deg"} for n, (d, s) in params.items()})


def test_auto_candidate_rules():
    """A term with a std above its prior's size (0.1 deg, 0.01 deg/Nm), or none, is not
    determined; the left-out terms are summarised in one line, not one name per term."""
    r = _result({"h1s1": (0.01, 0.02), "h7s1": (0.3, 18.8), "h7c1": (0.0, None),
                 "c2": (0.001, 0.005), "c7": (0.1, 1.1e4), "a3": (0.1, 5.0)})
    assert sorted(_undetermined(r)) == ["c7", "h7c1", "h7s1"]
    dropped = {f"h{j}{sc}{k}": ([] if j == 1 else ["undetermined"] if j == 7 else ["theta3"])
               for j in (1, 3, 7) for sc in "sc" for k in (1, 2)}
    text = _dropped_text(dropped)
    assert "12 term(s) (h1 of joints 1, 3, 7; h2 of joints 1, 3, 7)" in text
    assert "4 not separable" in text and "4 with no effect" in text and "4 not determined" in text
    assert "h3s1" not in text and len(text) < 300


@needs_data
def test_collapsed_width_is_held_and_reported():
    """A low-cost arm (contact sigma 2.3 mm, 100 rows): the evidence drives the length
    width to its floor; the floor rule holds it at the model's own 0.4 mm and says so."""
    model, _ = select_identified(model_from_urdf(MUKCA / "urdf" / "panda.urdf",
                                                 "ball_link")[0])
    rng = np.random.default_rng(0)
    devs = {n: rng.normal(0, model.prior.get(n, 2.0)) for n in model.identified}
    sigma = float(rng.uniform(1.0, 3.0))
    c = synthetic_contact_campaign(model.with_deviations(devs), n_positions=2, rows=25,
                                   seed=100, sigma=sigma)
    prior = Identification(model, c).solve(SolveOptions()).solver["prior"]
    col = prior["collapsed"]["length"]
    assert col["held"] and (col["at_floor"] or col["determined"] < 1.0)
    assert prior["scale"]["length_mm"] == pytest.approx(col["start"]) == pytest.approx(0.4)
    assert "held at the model's own sd 0.4" in _collapsed_text(prior)
    assert "manufacturing" in prior["floor_rule"]


@needs_data
def test_poor_fit_when_the_richer_set_wins_but_is_no_calibration():
    """The richer set decisively better by the evidence but itself not calibrated: the
    identified set's verdict becomes 'poor fit', naming the parameter it misses."""
    full, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    model, _ = select_identified(full, n_generic=0)
    poor = _keep(model, [n for n in model.identified if n != "alpha3"])
    c = synthetic_contact_campaign(poor, n_positions=2, rows=10, seed=1)
    ours = _result({"a3": (0.1, 0.01)})
    ours = type(ours)(**{**ours.__dict__, "solver": {"prior": {"log_evidence": -500.0}}})
    seen = {}

    def solve(m, campaign, options):
        seen["names"] = m.identified
        rich = _result({"alpha3": (0.8, 0.01), "a3": (0.1, 0.01)})
        return type(rich)(**{**rich.__dict__, "verdict": "not identifiable",
                             "verdict_reason": "rank 24 of 25",
                             "solver": {"prior": {"log_evidence": -400.0}}})

    m2, r2 = check_richer(poor, c, SolveOptions(), ours, solve)
    assert "alpha3" in seen["names"] and m2 is poor
    assert r2.verdict == "poor fit" and r2.verdict_reason.startswith("the model misses alpha3")
    assert r2.solver["selection"]["log_evidence_gain"] == pytest.approx(100.0)
    # a gain below ln(100) leaves the fit as it was
    ours_close = type(ours)(**{**ours.__dict__, "solver": {"prior": {"log_evidence": -403.0}}})
    _, r3 = check_richer(poor, c, SolveOptions(), ours_close, solve)
    assert r3.verdict == "calibrated" and "stands" in r3.solver["selection"]["reason"]


_THREE_R = """<robot name="three_r"><link name="base"/><link name="l1"/><link name="l2"/>
<link name="l3"/><link name="tip"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
<origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
<origin xyz="0 0 0" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
<limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
<joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
<origin xyz="0.4 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
<limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
<joint name="tj" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""


def test_a_socket_lost_at_a_generic_geometry_takes_its_spacing_with_it(tmp_path):
    """The selection moves the synthetic campaign onto geometries near the nominal; a socket
    whose every configuration fails there leaves with its spacing rows (a 3R arm's import
    stopped with an internal 'P2/0 is not a contact group' error, exit 2), and the set
    chosen for the 3R arm has 7 parameters, without d1 and theta1 (the base's height along
    and rotation about the first axis move every socket alike, which free socket centres
    and spacings cannot see)."""
    from symcal.analysis.selection import _moved_campaign, synthetic_contact_campaign
    from symcal.cli.main import main
    from symcal.kinematics.numik import NumericalIK
    from symcal.robots.urdf import model_from_urdf

    (tmp_path / "r.urdf").write_text(_THREE_R)
    model, _ = model_from_urdf(tmp_path / "r.urdf", "tip", base="base")
    c = synthetic_contact_campaign(model)
    real = NumericalIK.refine

    def refine(self, q, T):  # every row of P2/0 fails
        q2, ok = real(self, q, T)
        return q2, ok & (c.group[c.kind == "contact"] != "P2/0")

    NumericalIK.refine = refine
    try:
        moved = _moved_campaign(model, model, c)
    finally:
        NumericalIK.refine = real
    assert "P2/0" not in set(moved.group) and "P2/0~P2/1" not in set(moved.group)
    assert "P1/0~P1/1" in set(moved.group) and "P2/1" in set(moved.group)
    moved.validate(model.n_joints)
    assert main(["urdf", "import", str(tmp_path / "r.urdf"), "--base", "base", "--tip", "tip",
                 "--out", str(tmp_path / "r.toml")]) == 0
    from symcal.kinematics.model_toml import load_model

    ident = set(load_model(tmp_path / "r.toml").identified)
    assert len(ident) == 7 and not ident & {"d1", "theta1"}
