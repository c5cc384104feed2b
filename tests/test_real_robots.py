"""Real robots: exact URDF import, contact and spacing constraints, MUKCa import, split, evaluate."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from symcal.measurements.campaign import Campaign
from symcal.measurements.campaign_csv import campaign_from_csv, campaign_to_csv
from symcal.kinematics.chain import Chain
from symcal.cli.main import main
from symcal.errors import CampaignError, InputError
from symcal.use.evaluate import evaluate_contacts, split_campaign
from symcal.fit.identify import Identification, SolveOptions
from symcal.measurements.importers.mukca import campaign_from_mukca
from symcal.kinematics.model_toml import model_from_toml
from symcal.robots.urdf import model_from_urdf, urdf_fk
from symcal.analysis.selection import select_identified, synthetic_contact_campaign

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
URDFS = sorted((MUKCA / "urdf").glob("*.urdf")) if MUKCA.is_dir() else []
needs_data = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")


@needs_data
@pytest.mark.parametrize("urdf", URDFS, ids=lambda p: p.stem)
@pytest.mark.parametrize("tool", ["point", "frame"])
def test_urdf_conversion_is_exact(urdf, tool):
    """1,000 random configurations: the MDH model equals yourdfpy's own FK to 1e-9 mm."""
    model, ch = model_from_urdf(urdf, "ball_link", tool=tool)
    q = np.random.default_rng(1).uniform(model.limits[:, 0], model.limits[:, 1],
                                         (1000, model.n_joints))
    T = Chain(model).tool_pose(q)
    T_ref = urdf_fk(urdf, "ball_link", q)
    assert np.max(np.linalg.norm(T[:, :3, 3] - T_ref[:, :3, 3], axis=1)) <= 1e-9
    if tool == "frame":
        assert np.max(np.abs(T[:, :3, :3] - T_ref[:, :3, :3])) <= 1e-12
    np.testing.assert_allclose(model.limits, ch.limits)


@needs_data
def test_imported_model_round_trips_through_toml(tmp_path):
    model, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    assert main(["urdf", "import", str(MUKCA / "urdf" / "panda.urdf"), "--tip", "ball_link",
                 "--check", "50", "--out", str(tmp_path / "p.toml")]) == 0
    m2 = model_from_toml(tmp_path / "p.toml")
    np.testing.assert_allclose(m2.nominal, model.nominal, atol=1e-12)
    np.testing.assert_allclose(m2.base, model.base, atol=1e-15)
    assert {"theta1", "d1"}.isdisjoint(m2.identified) and m2.prior and "a8" in m2.identified


def _synthetic(model, seed=0, sigma=0.0, spacing=50.0):
    """Contact campaign of a perturbed robot: (campaign, true model)."""
    rng = np.random.default_rng(seed)
    devs = {n: rng.normal(0, 0.05 if model.is_angle(n) else 0.2) for n in model.identified}
    true = model.with_deviations(devs)
    c = synthetic_contact_campaign(true, n_positions=4, rows=30, spacing=spacing, seed=seed)
    if sigma:
        xyz = np.array(c.xyz)
        T = Chain(true).tool_pose(c.q[c.kind == "contact"])
        # noise enters as a tool-frame offset of the contact point
        xyz[c.kind == "contact"] = np.einsum("nji,nj->ni", T[:, :3, :3],
                                             rng.normal(0, sigma, (int((c.kind == "contact").sum()), 3)))
        c = c.with_xyz(xyz)
    return c, devs


@needs_data
def test_contact_and_spacing_recover_a_synthetic_panda():
    """Noise-free contact rows + 50 mm spacings: every identified deviation to 1e-6."""
    model, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    model, _ = select_identified(model)
    from dataclasses import replace
    model = replace(model, prior={})
    c, devs = _synthetic(model)
    r = Identification(model, c).solve(SolveOptions(reject_outliers=False, sigma_contact=0.01))
    assert r.success and r.verdict == "not measured"  # noise-free: too perfect to be data
    err = max(abs(r.parameters[n]["deviation"] - devs[n]) for n in model.identified)
    assert err <= 1e-6
    assert r.residuals["contact_rms_mm"] < 1e-6 and r.residuals["spacing_rms_mm"] < 1e-6


@needs_data
@pytest.mark.parametrize("sigma", [0.5, 1.2])
def test_contact_sigma_is_estimated_from_the_data(sigma):
    """Contact noise of known sigma above the 0.2 mm floor: the solve estimates it within 10%.

    A fixed 0.2 mm calls the same calibration a poor fit; the estimated sigma gives
    calibrated, and standard deviations that match the scatter of the deviations.
    """
    model, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    model, _ = select_identified(model)
    c, devs = _synthetic(model, seed=3, sigma=sigma)
    r = Identification(model, c).solve(SolveOptions(reject_outliers=False))
    est = r.solver["sigma_contact_mm"]
    assert r.solver["sigma_contact_estimated"] and abs(est / sigma - 1) < 0.10, est
    assert r.verdict == "calibrated" and "estimated from the data" in r.verdict_reason
    assert 0.7 < r.analysis["sigma_posterior"] < 1.3
    fixed = Identification(model, c).solve(SolveOptions(reject_outliers=False,
                                                        estimate_sigma_contact=False))
    assert fixed.solver["sigma_contact_mm"] == 0.2
    assert abs(fixed.analysis["sigma_posterior"] / (sigma / 0.2) - 1) < 0.15
    assert fixed.verdict == ("poor fit" if sigma / 0.2 > 3 else "calibrated")
    # the errors of the estimate are of the size of its standard deviations
    z = [(r.parameters[n]["deviation"] - devs[n]) / r.parameters[n]["std"] for n in model.identified]
    assert 0.4 < np.sqrt(np.mean(np.square(z))) < 1.6


@needs_data
def test_a_wrong_joint_order_is_not_a_calibration():
    """Reversed joints scatter far more than a seated ball can: poor fit, whatever the sigma."""
    model, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    model, _ = select_identified(model)
    c, _ = campaign_from_mukca(MUKCA / "data" / "panda_7", 50.0)
    rev = Campaign(c.kind, c.group, c.q[:, ::-1].copy(), c.xyz, c.length, c.line, c.source)
    r = Identification(model, rev).solve(SolveOptions())
    assert r.verdict == "poor fit" and r.solver["sigma_contact_mm"] > 10
    assert "more than a seated ball can" in r.verdict_reason


@needs_data
def test_without_spacing_the_scale_is_not_identifiable():
    model, _ = model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")
    model, _ = select_identified(model)
    c, _ = _synthetic(model)
    no_spacing = c.subset(np.flatnonzero(c.kind != "spacing"))
    from dataclasses import replace
    r = Identification(replace(model, prior={}), no_spacing).solve(SolveOptions(bounded=False))
    assert r.verdict == "not identifiable" and not no_spacing.has_length_reference


def test_contact_csv_round_trip_and_errors(tmp_path):
    c = Campaign(np.array(["contact"] * 4 + ["spacing"]), np.array(["A/0", "A/0", "A/1", "A/1",
                                                                     "A/0~A/1"]),
                 np.vstack([np.arange(8.0).reshape(4, 2), [np.nan, np.nan]]),
                 np.vstack([np.zeros((4, 3)), np.full((1, 3), np.nan)]),
                 np.array([np.nan] * 4 + [50.0]), np.arange(2, 7), "mem")
    campaign_to_csv(c, tmp_path / "c.csv", comments=["hello"])
    text = (tmp_path / "c.csv").read_text()
    assert text.startswith("# hello\nkind,group,q1,q2,x,y,z,length\n")
    assert "spacing,A/0~A/1,,,,,,50.0" in text
    c2 = campaign_from_csv(tmp_path / "c.csv", 2)
    assert c2.spacing_pairs() == [(4, "A/0", "A/1", 50.0)] and c2.contact_groups == ("A/0", "A/1")
    bad = text.replace("A/0~A/1", "A/0~B/9")
    (tmp_path / "b.csv").write_text(bad)
    with pytest.raises(CampaignError, match=r"line 7, column 2: spacing 'A/0~B/9': 'B/9' is not "
                                            "a contact group"):
        campaign_from_csv(tmp_path / "b.csv", 2)
    (tmp_path / "b.csv").write_text(text.replace("spacing,A/0~A/1,,", "spacing,A/0~A/1,3,"))
    with pytest.raises(CampaignError, match="a spacing row has no q1"):
        campaign_from_csv(tmp_path / "b.csv", 2)


@needs_data
def test_mukca_import(tmp_path):
    out = tmp_path / "p7.csv"
    assert main(["import", "mukca", str(MUKCA / "data" / "panda_7"), "--out", str(out)]) == 0
    c = campaign_from_csv(out, 7)
    raw = np.loadtxt(MUKCA / "data" / "panda_7" / "front" / "hole_0.csv", delimiter=",")
    rows = c.q[c.group == "front/0"]
    np.testing.assert_allclose(rows, np.degrees(raw), rtol=0, atol=1e-12)
    assert sorted(c.contact_groups) == ["front/0", "front/1", "right/0", "right/1"]
    assert [(a, b, L) for _, a, b, L in c.spacing_pairs()] == [("front/0", "front/1", 50.0),
                                                               ("right/0", "right/1", 50.0)]


def _mukca_copy(tmp_path):
    d = tmp_path / "robot"
    shutil.copytree(MUKCA / "data" / "panda_7", d)
    return d


@needs_data
def test_mukca_bad_folders(tmp_path):
    with pytest.raises(InputError, match="no such folder"):
        campaign_from_mukca(tmp_path / "nothere")
    (tmp_path / "empty" / "front").mkdir(parents=True)
    with pytest.raises(InputError, match="no <position>/hole_h.csv files"):
        campaign_from_mukca(tmp_path / "empty")
    d = _mukca_copy(tmp_path)
    (d / "front" / "hole_1.csv").unlink()
    with pytest.raises(InputError, match="expected hole_0.csv and hole_1.csv"):
        campaign_from_mukca(d)
    d = _mukca_copy(tmp_path / "b")
    f = d / "right" / "hole_0.csv"
    lines = f.read_text().splitlines()
    f.write_text("\n".join(lines[:3] + [lines[3] + ",0.1"] + lines[4:]) + "\n")
    with pytest.raises(CampaignError, match=r"hole_0.csv, line 4, column 8: 8 joint angles"):
        campaign_from_mukca(d)
    f.write_text("\n".join(lines[:2] + ["nan," + lines[2].split(",", 1)[1]] + lines[3:]) + "\n")
    with pytest.raises(CampaignError, match=r"line 3, column 1: 'nan' is not finite"):
        campaign_from_mukca(d)


@needs_data
@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace("ball_link", "tip_link"), "no link 'ball_link'"),
    (lambda t: t[: len(t) // 2], "malformed XML"),
    (lambda t: t.replace('name="panda_joint4" type="revolute"', 'name="panda_joint4" type="planar"'),
     "panda_joint4' is planar"),
])
def test_bad_urdfs(tmp_path, capsys, edit, match):
    bad = tmp_path / "bad.urdf"
    bad.write_text(edit((MUKCA / "urdf" / "panda.urdf").read_text()))
    assert main(["urdf", "import", str(bad), "--tip", "ball_link", "--out",
                 str(tmp_path / "m.toml")]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and not (tmp_path / "m.toml").exists()


@needs_data
def test_mimic_joint_on_the_chain_is_refused(tmp_path):
    text = (MUKCA / "urdf" / "panda.urdf").read_text()
    text = text.replace('<child link="panda_link3"/>',
                        '<child link="panda_link3"/>\n    <mimic joint="panda_joint2"/>', 1)
    (tmp_path / "m.urdf").write_text(text)
    with pytest.raises(InputError, match="mimics 'panda_joint2'"):
        model_from_urdf(tmp_path / "m.urdf", "ball_link")


@needs_data
def test_split_and_evaluate(tmp_path, capsys):
    c, _ = campaign_from_mukca(MUKCA / "data" / "panda_3")
    train, test = split_campaign(c, 0.7, seed=3)
    for g in c.contact_groups:
        n, k = int(np.sum(c.group == g)), int(np.sum(train.group == g))
        assert abs(k - 0.7 * n) <= 1 and k + int(np.sum(test.group == g)) == n
    assert len(train.spacing_rows) == len(test.spacing_rows) == 6
    tr, te = split_campaign(c, fit_on="frontcenter")
    assert set(tr.contact_groups) == {"frontcenter/0", "frontcenter/1"}
    assert "frontcenter/0" not in te.contact_groups
    # evaluate: a hand computation on the authors' model
    authors, _ = model_from_urdf(MUKCA / "calibrated_urdf" / "panda_3" / "panda.urdf", "ball_link")
    e = evaluate_contacts(authors, te)
    x = Chain(authors).tool_pose(te.q[te.group == "backleft/0"])[:, :3, 3]
    assert e["per_socket"]["backleft/0"]["rms_mm"] == pytest.approx(
        np.sqrt(np.mean(np.sum((x - x.mean(0)) ** 2, axis=1))), rel=1e-12)
    assert 0.1 < e["consistency_rms_mm"] < 0.5 and len(e["spacing"]) == 5


@needs_data
def test_plain_pipeline_on_real_data_is_calibrated(tmp_path):
    """urdf import, import mukca, solve with defaults: verdict calibrated, outliers by line."""
    u, d = MUKCA / "urdf" / "panda.urdf", MUKCA / "data" / "panda_2_clean"
    assert main(["urdf", "import", str(u), "--tip", "ball_link", "--check", "20",
                 "--out", str(tmp_path / "m.toml")]) == 0
    assert main(["import", "mukca", str(d), "--out", str(tmp_path / "c.csv")]) == 0
    assert main(["solve", "--model", str(tmp_path / "m.toml"), "--data", str(tmp_path / "c.csv"),
                 "--out", str(tmp_path / "r.json"), "--model-out", str(tmp_path / "cal.toml"),
                 "--quiet"]) == 0
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["verdict"] == "calibrated" and r["residuals"]["contact_rms_mm"] < 0.35
    assert r["residuals"]["rejected_lines"]  # the ball left its socket on a few rows
    lines = (tmp_path / "c.csv").read_text().splitlines()
    assert all(lines[k - 1].startswith("contact,") for k in r["residuals"]["rejected_lines"])
    # wrong units are still refused: the same joints in radians
    c = campaign_from_csv(tmp_path / "c.csv", 7)
    rad = Campaign(c.kind, c.group, np.radians(c.q), c.xyz, c.length, c.line, c.source)
    campaign_to_csv(rad, tmp_path / "rad.csv")
    assert main(["solve", "--model", str(tmp_path / "m.toml"), "--data", str(tmp_path / "rad.csv"),
                 "--out", str(tmp_path / "r2.json"), "--quiet"]) == 1
    r2 = json.loads((tmp_path / "r2.json").read_text())
    assert r2["verdict"] != "calibrated" and "radians?" in r2["verdict_reason"]


@needs_data
def test_urdf_export_is_exact_and_keeps_everything_else(tmp_path):
    """The exported URDF's own FK (yourdfpy) equals the calibrated model; meshes ride along."""
    from lxml import etree

    from symcal.robots.urdf_export import export_urdf
    u = MUKCA / "urdf" / "panda.urdf"
    nominal, _ = model_from_urdf(u, "ball_link")
    rng = np.random.default_rng(4)
    devs = {n: rng.normal(0, 0.1 if nominal.is_angle(n) else 0.5) for n in nominal.identified}
    cal = nominal.with_deviations(devs)
    out = tmp_path / "cal.urdf"
    info = export_urdf(nominal, cal, u, out, "ball_link")
    assert info["tip_joint"] == "ball_joint" and len(info["joints"]) == 7
    q = rng.uniform(cal.limits[:, 0], cal.limits[:, 1], (300, 7))
    T_cal = Chain(cal).tool_pose(q)
    T_exp = urdf_fk(out, "ball_link", q)
    assert np.max(np.linalg.norm(T_cal[:, :3, 3] - T_exp[:, :3, 3], axis=1)) <= 1e-9
    # Every element but the chain's joint origins is unchanged, meshes and fingers included.
    old, new = etree.parse(str(u)).getroot(), etree.parse(str(out)).getroot()
    changed = set(info["joints"]) | {info["tip_joint"]}
    for a, b in zip(old.iter(), new.iter()):
        assert a.tag == b.tag
        inside_changed = a.tag == "origin" and a.getparent().tag == "joint" and \
            a.getparent().get("name") in changed
        if not inside_changed:
            assert dict(a.attrib) == dict(b.attrib), (a.tag, a.attrib)
    # A link keeps its pose relative to its MDH frame, so a mesh given in the link
    # frame stays attached: the finger link (off the chain) rides on the hand.
    import yourdfpy
    for path, model in ((u, nominal), (out, cal)):
        r = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
        cfg = dict(zip([f"panda_joint{i}" for i in range(1, 8)], np.radians(q[0])))
        r.update_cfg(cfg)
        hand = np.array(r.get_transform("panda_leftfinger", "panda_hand"))
        ball = np.array(r.get_transform("ball_link", "panda_link0"))[:3, 3] * 1000
        assert np.allclose(ball, Chain(model).tool_pose(q[:1])[0, :3, 3], atol=1e-9)
        assert np.allclose(hand[:3, 3], [0, 0, 0.0584], atol=1e-12)


def test_tx60_model_urdf_model_round_trip(tmp_path, model):
    from symcal.robots.urdf_export import urdf_from_model
    tx = model.with_deviations({"a2": 0.3, "theta3": 0.1, "beta2": 0.05, "d4": -0.2})
    urdf_from_model(tx, tmp_path / "tx60.urdf")
    back, _ = model_from_urdf(tmp_path / "tx60.urdf", "tool", tool="frame")
    q = np.random.default_rng(0).uniform(tx.limits[:, 0], tx.limits[:, 1], (500, 6))
    T1, T2 = Chain(tx).tool_pose(q), Chain(back).tool_pose(q)
    T3 = urdf_fk(tmp_path / "tx60.urdf", "tool", q)
    assert np.max(np.abs(T1 - T2)) <= 1e-9 and np.max(np.abs(T1 - T3)) <= 1e-9
    # the near-parallel pair 2-3 comes back in the beta form
    assert back.nominal[1, 1] == 0.0 and abs(back.nominal[1, 4] - 0.05) < 1e-9


@needs_data
def test_cli_export_refuses_a_foreign_model(tmp_path, capsys):
    assert main(["urdf", "export", "--model", "tx60", "--urdf", str(MUKCA / "urdf" / "panda.urdf"),
                 "--out", str(tmp_path / "x.urdf")]) == 2
    assert "6 joints, but the chain" in capsys.readouterr().err
    assert not (tmp_path / "x.urdf").exists()


@needs_data
def test_simulate_contact_for_an_imported_7_axis_arm(tmp_path):
    """symcal simulate --kind contact (numerical IK) and a solve that recovers the truth."""
    m, c, t = tmp_path / "m.toml", tmp_path / "c.csv", tmp_path / "t.json"
    assert main(["urdf", "import", str(MUKCA / "urdf" / "iiwa14.urdf"), "--tip", "ball_link",
                 "--check", "20", "--out", str(m)]) == 0
    assert main(["simulate", "--model", str(m), "--kind", "contact", "--spheres", "4",
                 "--poses-per-sphere", "30", "--sigma", "0.1", "--out", str(c), "--truth",
                 str(t), "--seed", "5"]) == 0
    assert main(["solve", "--model", str(m), "--data", str(c), "--out", str(tmp_path / "r.json"),
                 "--sigma-contact", "0.1", "--quiet"]) == 0
    r, truth = (json.loads((tmp_path / f).read_text()) for f in ("r.json", "t.json"))
    assert r["verdict"] == "calibrated" and 0.7 < r["analysis"]["sigma_posterior"] < 1.3
    for name, p in r["parameters"].items():
        assert abs(p["deviation"] - truth["deviations"][name]) <= 4 * p["std"], name


@needs_data
def test_urdf_import_from_another_base_link():
    """--base panda_link2: the chain joint3..joint7, exact against yourdfpy in that frame."""
    u = MUKCA / "urdf" / "panda.urdf"
    model, ch = model_from_urdf(u, "ball_link", base="panda_link2")
    assert ch.joints == [f"panda_joint{i}" for i in range(3, 8)] and model.n_joints == 5
    q = np.random.default_rng(2).uniform(model.limits[:, 0], model.limits[:, 1], (200, 5))
    T, T_ref = Chain(model).tool_pose(q), urdf_fk(u, "ball_link", q, base="panda_link2")
    assert np.max(np.abs(T[:, :3, 3] - T_ref[:, :3, 3])) <= 1e-9
    with pytest.raises(InputError, match="'panda_leftfinger' is not on the path"):
        model_from_urdf(u, "ball_link", base="panda_leftfinger")
