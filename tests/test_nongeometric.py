"""Joint-error terms (harmonics of each joint's angle): the chain, recovery of known terms,
the choice by the evidence, the model file and the errors a user makes."""

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from symcal.analysis.selection import select_identified, select_terms, synthetic_contact_campaign
from symcal.errors import InputError, ModelError
from symcal.fit.identify import Identification, SolveOptions
from symcal.analysis.nongeometric import Terms, parse_mode, solve_nongeometric, with_terms
from symcal.kinematics.chain import Chain
from symcal.kinematics.model_toml import load_model, model_from_toml, model_to_toml
from symcal.robots.urdf import model_from_urdf

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
pytestmark = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")
SIGMA = 0.02  # seating noise [mm]


@pytest.fixture(scope="module")
def panda():
    model, _ = select_identified(model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")[0])
    return model


@pytest.fixture(scope="module")
def truth(panda):
    """Harmonics of order 2 and compliance on joints 1-6 (the ball is 0.09 mm from axis 7,
    so joint 7's terms move it by 1e-4 mm: the data cannot see them, which test_joint7
    shows). Joint 1 is vertical: gravity puts no torque on it, and its compliance goes."""
    full = with_terms(panda, Terms(2, compliance=True), joints=range(1, 7))
    rng = np.random.default_rng(3)
    devs = {n: rng.normal(0, 0.1 if panda.is_angle(n) else 0.3) for n in panda.identified}
    devs.update({n: rng.normal(0, 0.05) for n in full.terms if n.startswith("h")})
    devs.update({n: rng.normal(0, 0.01) for n in full.terms if n.startswith("c")})
    campaign = synthetic_contact_campaign(full.with_deviations(devs), n_positions=4, rows=40,
                                          seed=3)
    m, dropped = select_terms(full, campaign)
    assert dropped == {"c1": {}}  # no effect at all
    del devs["c1"]
    return m, devs, campaign


def _noisy(model, devs, campaign, seed):
    contact = campaign.kind == "contact"
    T = Chain(model.with_deviations(devs)).tool_pose(campaign.q[contact])
    rng = np.random.default_rng(seed)
    xyz = campaign.xyz.copy()
    xyz[contact] = np.einsum("nji,nj->ni", T[:, :3, :3],
                             rng.normal(0, SIGMA, (contact.sum(), 3)))
    return campaign.with_xyz(xyz)


def test_terms_shift_the_joint_angles(panda):
    """The chain with terms equals the geometric chain at q + sum a sin(kq) + b cos(kq)."""
    m = with_terms(panda, Terms(2))
    rng = np.random.default_rng(0)
    values = {n: rng.normal(0, 0.5) for n in m.terms}
    m = m.with_deviations(values)
    q = rng.uniform(m.limits[:, 0], m.limits[:, 1], (20, 7))
    q_eff = q.copy()
    for name, v in values.items():
        j, sc, k = int(name[1]), name[2], int(name[3])
        f = np.sin if sc == "s" else np.cos
        q_eff[:, j - 1] += v * f(k * np.radians(q[:, j - 1]))
    got = Chain(m).tool_pose(q)
    want = Chain(panda).tool_pose(q_eff)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert len(m.terms) == 28 and m.parameter_names[-1] == "h7c2"
    assert m.index("h1s1") == 40 and m.is_angle("h3c2") and m.unit("h3c2") == "deg"


def _gravity_torques(model, q_deg):
    """The compliance proxy's torques [N m], in plain numpy: 1 kg at every link's middle."""
    from symcal.kinematics.chain import params_to_internal
    from symcal.kinematics.reference import link_transforms

    n = model.n_joints
    p = params_to_internal(model.nominal.reshape(-1), n + 1)
    tau = np.zeros((len(q_deg), n))
    for r, q in enumerate(np.radians(q_deg)):
        T, origins, axes = np.asarray(model.base, float), [], []
        for i in range(n):
            origins.append(T[:3, 3])
            axes.append(T[:3, 2])
            T = T @ link_transforms(q[i], *p[5 * i:5 * i + 5])
        points = [*origins, T[:3, 3], (T @ link_transforms(0.0, *p[5 * n:]))[:3, 3]]
        mids = [(points[i] + points[i + 1]) / 2 for i in range(n + 1)]
        for j in range(n):
            moment = sum(np.cross((mids[i] - origins[j]) / 1000, [0, 0, -9.81])
                         for i in range(j, n + 1))
            tau[r, j] = axes[j] @ moment
    return tau


def test_compliance_adds_c_times_the_gravity_torque(panda):
    m = with_terms(panda, Terms(0, compliance=True))
    values = {"c2": 0.02, "c4": -0.01, "c6": 0.03}
    m = m.with_deviations(values)
    q = np.random.default_rng(1).uniform(m.limits[:, 0], m.limits[:, 1], (20, 7))
    tau = _gravity_torques(panda, q)
    assert np.all(np.abs(tau[:, 0]) < 1e-12)  # joint 1 is vertical
    q_eff = q.copy()
    for name, c in values.items():
        j = int(name[1:]) - 1
        q_eff[:, j] += c * tau[:, j]  # deg/(N m) x N m
    np.testing.assert_allclose(Chain(m).tool_pose(q), Chain(panda).tool_pose(q_eff), rtol=0,
                               atol=1e-9)
    assert m.unit("c2") == "deg/Nm" and m.parameter_names[-7:] == tuple(f"c{j}" for j in
                                                                          range(1, 8))


def test_noise_free_recovery(truth):
    """No noise, no prior: every term and every geometric deviation to 1e-6 (relative)."""
    m, devs, campaign = truth
    r = Identification(replace(m, prior={}), campaign).solve(SolveOptions(
        prior="fixed", reject_outliers=False, estimate_sigma_contact=False, sigma_contact=0.05))
    assert r.success and r.verdict == "not measured"  # noise-free: too perfect to be data
    got = r.deviations()
    scale = max(abs(v) for v in devs.values())
    err = {n: abs(got[n] - devs[n]) for n in m.identified}
    assert max(err.values()) <= 1e-6 * scale, max(err.items(), key=lambda kv: kv[1])


def test_noisy_recovery_within_4_std(truth):
    """Seating noise of 0.02 mm, no prior: every term within 4 std of the truth."""
    m, devs, campaign = truth
    c = _noisy(m, devs, campaign, seed=11)
    r = Identification(replace(m, prior={}), c).solve(SolveOptions(
        prior="fixed", reject_outliers=False, estimate_sigma_contact=False, sigma_contact=SIGMA))
    assert r.success
    z = {n: (r.deviations()[n] - devs[n]) / r.std()[n] for n in m.terms}
    assert max(abs(v) for v in z.values()) < 4.0, z
    # and the std is honest, not inflated: the z-scores have a spread near 1
    assert 0.5 < np.sqrt(np.mean(np.square(list(z.values())))) < 1.6


def test_joint7_terms_have_the_std_of_unseen_terms(panda, truth):
    """The ball 0.09 mm off axis 7: the data cannot see joint 7's terms, and the std says so."""
    _, devs, campaign = truth
    m = with_terms(panda, Terms(1), joints=[6, 7])
    r = Identification(replace(m, prior={}), campaign).solve(SolveOptions(
        prior="fixed", reject_outliers=False, estimate_sigma_contact=False, sigma_contact=SIGMA))
    std = r.std()
    for n in ("h7s1", "h7c1"):  # no std (not identifiable) or one of degrees: no information
        assert std[n] is None or std[n] > 1.0, (n, std[n], r.analysis.get("rank"))
    assert std["h6s1"] < 0.05 and std["h6c1"] < 0.05


def test_auto_chooses_by_evidence(panda, truth):
    """A geometric truth gets no terms; a truth with harmonics gets them."""
    m, devs, campaign = truth
    geometric = {n: v for n, v in devs.items() if n in panda.identified}

    def solve(model, c, o, x0=None):
        return Identification(model, c, compiled=False).solve(o, x0=x0)

    # the geometric truth's own configurations
    c0 = synthetic_contact_campaign(panda.with_deviations(geometric), n_positions=4, rows=40,
                                    seed=3)
    c0 = _noisy(panda, geometric, c0, seed=5)
    picked, r0 = solve_nongeometric(panda, c0, SolveOptions(), "auto", solve=solve)
    info = r0.solver["nongeometric"]
    assert info["chosen"] == "geometric" and not picked.terms, info["reason"]
    c2 = _noisy(m, devs, campaign, seed=5)
    picked, r2 = solve_nongeometric(panda, c2, SolveOptions(), "auto", solve=solve)
    info = r2.solver["nongeometric"]
    assert info["chosen"] == "compliance+h2", info["reason"]
    ev = {c["terms"]: c["log_evidence"] for c in info["candidates"]}
    assert ev["compliance+h2"] > ev["geometric"] + 10  # decisive: the data ask for the terms
    err = [abs(r2.deviations()[n] - devs.get(n, 0.0)) for n in picked.terms]
    assert max(err) < 4 * max(r2.std()[n] for n in picked.terms)


def test_harmonic_scale_does_not_depend_on_its_start(truth):
    """The evidence loop moves the terms' prior scale to where the data put it."""
    m, devs, campaign = truth
    c = _noisy(m, devs, campaign, seed=7)
    scales = []
    for start in (0.1, 0.02):
        mm = replace(m, prior={**m.prior, **{n: start for n in m.terms if n.startswith("h")}})
        r = Identification(mm, c).solve(SolveOptions())
        scales.append(r.solver["prior"]["scale"]["harmonic_deg"])
    assert scales[0] == pytest.approx(scales[1], rel=0.01)
    true_rms = np.sqrt(np.mean([devs[n] ** 2 for n in m.terms if n.startswith("h")]))
    assert 0.5 * true_rms < scales[0] < 2.0 * true_rms  # the scale the terms were drawn with


def test_model_file_round_trip(tmp_path, panda):
    m = with_terms(panda, Terms(2, True), joints=[2, 4]).with_deviations(
        {"h2s1": 0.03, "h4c2": -0.02, "c4": 0.004})
    path = tmp_path / "m.toml"
    model_to_toml(m, path)
    back = model_from_toml(path)
    assert back.terms == m.terms and set(back.identified) == set(m.identified)
    assert back.prior == m.prior
    q = np.random.default_rng(1).uniform(m.limits[:, 0], m.limits[:, 1], (5, 7))
    np.testing.assert_allclose(Chain(back).tool_pose(q), Chain(m).tool_pose(q), atol=1e-12)
    text = path.read_text()
    assert "[nongeometric.values]" in text and "h4c2 = -0.02" in text and "c4 = 0.004" in text
    assert "prior_compliance = 0.01" in text


@pytest.mark.parametrize("table, message", [
    ("harmonics = 5", "nongeometric.harmonics: expected a harmonic order 0..4"),
    ("joints = [9]", "nongeometric.joints: joint 9 does not exist (the model has joints 1..6)"),
    ("values = { h9s1 = 0.1 }", "joint 9 does not exist"),
    ("values = { h2x1 = 0.1 }", "not a joint-error term"),
])
def test_bad_model_file(tmp_path, table, message):
    text = load_model("tx60").source
    path = tmp_path / "bad.toml"
    path.write_text(Path(text).read_text() + f"\n[nongeometric]\n{table}\n")
    with pytest.raises(ModelError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[")):
        model_from_toml(path)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "symcal", *args], cwd=cwd,
                          capture_output=True, text=True)


def test_cli_bad_order_and_bad_file(tmp_path):
    """One line, exit 2, no output, for an order above 4 and a term on a missing joint."""
    sim = _cli("simulate", "--model", "tx60", "--out", "c.csv", "--truth", "t.json",
               "--spheres", "2", "--poses-per-sphere", "10", cwd=tmp_path)
    assert sim.returncode == 0, sim.stderr
    p = _cli("solve", "--model", "tx60", "--data", "c.csv", "--out", "r.json",
             "--nongeometric", "h5", cwd=tmp_path)
    assert p.returncode == 2 and "harmonic order must be 1..4" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "r.json").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(load_model("tx60").source).read_text()
                   + "\n[nongeometric]\nharmonics = 1\njoints = [1, 7]\n")
    p = _cli("solve", "--model", "bad.toml", "--data", "c.csv", "--out", "r.json", cwd=tmp_path)
    assert p.returncode == 2 and "joint 7 does not exist" in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "r.json").exists()


def test_parse_mode():
    assert parse_mode("auto") == "auto" and parse_mode("none") == "none"
    assert parse_mode("H2") == Terms(2) and parse_mode("compliance+h1") == Terms(1, True)
    assert parse_mode("c") == Terms(0, True) and Terms(3, True).label == "compliance+h3"
    for bad in ("h0", "h9", "harmonics", "2", "compliance+h5"):
        with pytest.raises(InputError):
            parse_mode(bad)


def test_result_json_names_the_terms(tmp_path, truth):
    m, devs, campaign = truth
    c = _noisy(m, devs, campaign, seed=2)
    _, r = solve_nongeometric(m, c, SolveOptions(), Terms(1))
    r.to_json(tmp_path / "r.json")
    d = json.loads((tmp_path / "r.json").read_text())
    ng = d["solver"]["nongeometric"]
    assert ng["mode"] == "h1" and "h3s1" in ng["terms"] and "h3s2" not in ng["terms"]
    assert d["parameters"]["h3s1"]["unit"] == "deg"
    assert "harmonic_deg" in d["solver"]["prior"]["scale"]


def test_compensation_uses_the_terms():
    """Joint commands from a calibration with terms put the true tool on the target."""
    from symcal.kinematics.frames import camera_frames_looking_at
    from symcal.use.compensate import Targets, compensate

    nominal = load_model("tx60")
    true = with_terms(nominal, Terms(1, True)).with_deviations(
        {"h2s1": 0.05, "h3c1": -0.04, "c2": 0.003, "c3": 0.002, "theta2": 0.1})
    rng = np.random.default_rng(0)
    n = 40
    P = rng.uniform([300, -250, -250], [500, 250, 0], (n, 3))
    T = camera_frames_looking_at(P, np.zeros(n), rng.uniform(0, 20, n), rng.uniform(0, 360, n),
                                 rng.uniform(-90, 90, n))
    out = compensate(nominal, true, Targets(T, np.full((n, 6), np.nan), np.arange(n), "rpy",
                                            "mem"), q_ref=(0, 30, 100, 0, 50, 0))
    ok = [r for r in out["rows"] if r["ok"]]
    assert len(ok) >= 0.9 * n
    q = np.array([r["q"] for r in ok])
    got = Chain(true).tool_pose(q)[:, :3, 3]
    want = T[[r["line"] for r in ok], :3, 3]
    assert np.abs(got - want).max() < 1e-6  # mm
    # and the nominal commands miss by the terms' effect
    ok0 = [r for r in compensate(nominal, nominal, Targets(
        T, np.full((n, 6), np.nan), np.arange(n), "rpy", "mem"), q_ref=(0, 30, 100, 0, 50, 0))
        ["rows"] if r["ok"]]
    miss = Chain(true).tool_pose(np.array([r["q"] for r in ok0]))[:, :3, 3] \
        - T[[r["line"] for r in ok0], :3, 3]
    assert np.linalg.norm(miss, axis=1).mean() > 0.1


def test_urdf_export_writes_the_terms_beside_the_urdf(tmp_path, panda):
    """The URDF holds the geometric part; its side file, applied as its comments say, gives
    the full model's forward kinematics."""
    import yaml

    from symcal.robots.urdf import chain_from_urdf

    urdf = MUKCA / "urdf" / "panda.urdf"
    cal = with_terms(panda, Terms(2, True)).with_deviations(
        {"a2": 0.3, "theta3": 0.05, "h2s1": 0.04, "h4c2": -0.03, "c2": 0.01, "c4": -0.005})
    model_to_toml(cal, tmp_path / "cal.toml")
    p = _cli("urdf", "export", "--model", "cal.toml", "--urdf", str(urdf), "--out", "cal.urdf",
             cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "cal.joint_errors.yaml: the 35 joint-error terms" in p.stdout
    # the FK check is against the geometric part, and the terms' share is stated, as the
    # independent difference of the full model's FK and the URDF's
    assert "exported URDF against the geometric part of cal.toml" in p.stdout
    line = next(x for x in p.stdout.splitlines() if "with its 35 joint-error terms" in x)
    qq = np.random.default_rng(0).uniform(cal.limits[:, 0], cal.limits[:, 1], (200, 7))
    d = np.linalg.norm(Chain(cal).tool_pose(qq)[:, :3, 3]
                       - chain_from_urdf(tmp_path / "cal.urdf", "ball_link").fk(qq)[:, :3, 3], axis=1)
    assert f"{float(np.max(d)):.3g} mm largest" in line and float(np.max(d)) > 0.01
    side = yaml.safe_load((tmp_path / "cal.joint_errors.yaml").read_text())
    assert side["format"] == "symcal-joint-errors-1" and len(side["terms"]) == 35
    q = np.random.default_rng(4).uniform(cal.limits[:, 0], cal.limits[:, 1], (30, 7))
    qr = np.radians(q)
    # the gravity torques from the side file's proxy masses and the URDF alone
    assert side["masses_from"] == "proxy"
    links = [m["link"] for m in side["masses"]]
    order = list(dict.fromkeys(links))
    frames = {name: chain_from_urdf(tmp_path / "cal.urdf", name).fk(q[:, :k + 1])
              for k, name in enumerate(order)}
    axis_in_link = chain_from_urdf(tmp_path / "cal.urdf", "ball_link").axes
    tau = np.zeros((len(q), 7))
    for j in range(7):
        Tj = frames[order[j]]
        axis, o = Tj[:, :3, :3] @ axis_in_link[j], Tj[:, :3, 3] / 1000
        for m in side["masses"]:
            if order.index(m["link"]) < j:
                continue
            Tm = frames[m["link"]]
            pw = (Tm[:, :3, :3] @ np.array(m["xyz_m"]) * 1000 + Tm[:, :3, 3]) / 1000
            tau[:, j] += np.einsum("ni,ni->n", axis, np.cross(pw - o, [0, 0, -9.81 * m["mass_kg"]]))
    np.testing.assert_allclose(tau, _gravity_torques(cal.geometric(), q), rtol=0, atol=1e-9)
    q_eff = qr.copy()
    for t in side["terms"].values():
        j = t["joint_index"] - 1
        if t["kind"] == "compliance":
            q_eff[:, j] += t["value_rad_per_Nm"] * tau[:, j]
        else:
            f = np.sin if t["kind"] == "sin" else np.cos
            q_eff[:, j] += t["value_rad"] * f(t["order"] * qr[:, j])
    got = chain_from_urdf(tmp_path / "cal.urdf", "ball_link").fk(np.degrees(q_eff))[:, :3, 3]
    want = Chain(cal).tool_pose(q)[:, :3, 3]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_auto_on_a_model_without_prior():
    """The TX60 model declares no prior: the geometric fit's evidence is the flat one, and
    auto still compares it with the candidates (geometric truth: geometric; a truth with
    transmission-like harmonics: harmonics)."""
    from symcal.sim.simulate import SimulationSettings, simulate_campaign

    tx60 = load_model("tx60")
    settings = SimulationSettings(n_spheres=3, poses_per_sphere=30, seed=1)
    c, _ = simulate_campaign(tx60, None, settings)
    _, r = solve_nongeometric(tx60, c, SolveOptions(), "auto")
    assert r.solver["nongeometric"]["chosen"] == "geometric", r.solver["nongeometric"]["reason"]
    assert r.solver["nongeometric"]["candidates"][0]["log_evidence"] is not None
    devs = {"theta2": 0.01, "h2s1": 0.03, "h3c1": -0.03, "h5s1": 0.04}
    c2, _ = simulate_campaign(with_terms(tx60, Terms(1)), devs, settings)
    picked, r2 = solve_nongeometric(tx60, c2, SolveOptions(), "auto")
    assert r2.solver["nongeometric"]["order"] >= 1, r2.solver["nongeometric"]["reason"]
    for n in ("h2s1", "h3c1", "h5s1"):
        assert abs(r2.deviations()[n] - devs[n]) < 4 * r2.std()[n], (n, r2.deviations()[n])


def test_compliance_uses_the_urdf_inertials():
    """Gen3 lite's URDF has <inertial> elements: the gravity torques the chain uses are theirs,
    against an independent computation on the URDF with yourdfpy's own kinematics."""
    import casadi as ca

    from symcal.kinematics.chain import gravity_torques_sx
    from symcal.robots._urdfxml import _load
    from symcal.robots.urdf import model_from_urdf

    path = MUKCA / "urdf" / "gen3lite.urdf"
    model, ch = model_from_urdf(path, "ball_link")
    assert len(model.masses) >= 6
    n = model.n_joints
    q_sym, p_sym = ca.SX.sym("q", n), ca.SX.sym("p", model.n_geometric)
    tau_fun = ca.Function("tau", [q_sym, p_sym], [ca.vertcat(*gravity_torques_sx(
        np.asarray(model.base), q_sym, p_sym, n, model.masses))])
    urdf = _load(path)
    robot = urdf.robot
    parent = {j.child: j for j in robot.joints}
    joints = [next(j for j in robot.joints if j.name == name) for name in ch.joints]

    def below(link, ancestor):
        while True:
            if link == ancestor:
                return True
            if link not in parent:
                return False
            link = parent[link].parent

    rng = np.random.default_rng(2)
    p = Chain(model).p_nominal[:model.n_geometric]
    for q in rng.uniform(np.radians(model.limits[:, 0]), np.radians(model.limits[:, 1]),
                         (10, n)):
        urdf.update_cfg(dict(zip(ch.joints, q)))
        want = np.zeros(n)
        for j, joint in enumerate(joints):
            Tj = urdf.get_transform(joint.child)
            axis, o = Tj[:3, :3] @ np.asarray(joint.axis, float), Tj[:3, 3]
            for lk in robot.links:
                if lk.inertial is None or not lk.inertial.mass or not below(lk.name, joint.child):
                    continue
                c = (urdf.get_transform(lk.name) @ lk.inertial.origin)[:3, 3]
                want[j] += axis @ np.cross(c - o, [0, 0, -9.81 * lk.inertial.mass])
        got = np.asarray(tau_fun(q, p)).ravel()
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # and the compliance terms of this model use them
    m = with_terms(model, Terms(0, True)).with_deviations({"c2": 0.02})
    assert m.gravity_masses == model.masses and Chain(m).n_params == model.n_geometric + n


def test_masses_survive_the_model_file_and_the_export(tmp_path):
    """urdf import -> model file -> urdf export keeps the inertial masses: the torques are the
    same after the round trip, and the side file names them."""
    import yaml

    from symcal.robots.urdf import model_from_urdf

    path = MUKCA / "urdf" / "gen3lite.urdf"
    model, _ = model_from_urdf(path, "ball_link")
    cal = with_terms(model, Terms(0, True)).with_deviations({"c2": 0.01, "c3": -0.004})
    model_to_toml(cal, tmp_path / "cal.toml")
    back = model_from_toml(tmp_path / "cal.toml")
    np.testing.assert_allclose(np.array(back.masses), np.array(cal.masses), rtol=0, atol=1e-12)
    assert back.terms == cal.terms
    q = np.random.default_rng(5).uniform(cal.limits[:, 0], cal.limits[:, 1], (10, 6))
    np.testing.assert_allclose(Chain(back).tool_pose(q), Chain(cal).tool_pose(q), atol=1e-9)
    p = _cli("urdf", "export", "--model", "cal.toml", "--urdf", str(path), "--out", "cal.urdf",
             cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    side = yaml.safe_load((tmp_path / "cal.joint_errors.yaml").read_text())
    assert side["masses_from"] == "inertials"
    assert sum(m["mass_kg"] for m in side["masses"]) == pytest.approx(
        sum(m[1] for m in model.masses))
    bad = tmp_path / "bad.toml"
    bad.write_text((tmp_path / "cal.toml").read_text() + "\n[[mass]]\nframe = 9\nkg = 1.0\n"
                   "xyz = [0, 0, 0]\n")
    with pytest.raises(ModelError, match=r"mass\[\d+\]\.frame: expected a frame number 1\.\.6"):
        model_from_toml(bad)
