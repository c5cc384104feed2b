"""``symcal plan --choose-from``: K of a recorded campaign's rows, chosen by design.

The information with the socket centres eliminated jointly (the spacings
couple them) is checked against an independent full Fisher matrix built from
finite differences of the forward kinematics; the low-rank gains against a
recomputation; the choice against random subsets and its own bound; the CLI
as a user meets it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from symcal.analysis.selection import select_identified, synthetic_contact_campaign
from symcal.cli.main import main
from symcal.kinematics.chain import Chain
from symcal.measurements.campaign import MIN_CONTACT_ROWS
from symcal.measurements.campaign_csv import campaign_from_csv, campaign_to_csv
from symcal.planning import design as D
from symcal.planning.choose import choose_rows, random_subset
from symcal.planning.exchange import _lowrank, _scratch_gain

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
pytestmark = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")


@pytest.fixture(scope="module")
def panda():
    from symcal.robots.urdf import model_from_urdf

    model, _ = select_identified(model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")[0])
    campaign = synthetic_contact_campaign(model, n_positions=4, rows=25, seed=3, sigma=0.05)
    return model, campaign


def _full_fisher_schur(model, campaign, w, sigma_c, sigma_s):
    """Independent: the Fisher matrix of (parameters, every socket centre) from central
    differences of the chain's tool point, spacings linearised at the nominal socket means,
    the centres eliminated by an explicit Schur complement; the prior added."""
    from symcal.fit.rowfuns import decision_units

    chain = Chain(model)
    names = list(model.identified)
    x_to_internal, _ = decision_units(model)
    rows = np.flatnonzero(campaign.kind == "contact")
    groups = list(dict.fromkeys(map(str, campaign.group[rows])))
    G, p = len(groups), len(names)
    p0 = chain.p_nominal.copy()
    idx = [model.index(n) for n in names]

    def tool(pvec):
        return chain.tool_pose(campaign.q[rows], chain.external(pvec))[:, :3, 3]

    J = np.zeros((len(rows), 3, p))
    for k in range(p):
        h = 1e-4
        dp = np.zeros_like(p0)
        dp[idx[k]] = h * x_to_internal[k]
        J[:, :, k] = (tool(p0 + dp) - tool(p0 - dp)) / (2 * h)
    full = np.zeros((len(rows) * 3 + 16, p + 3 * G))
    r = 0
    gi = {g: i for i, g in enumerate(groups)}
    for i, row in enumerate(rows):
        g = gi[str(campaign.group[row])]
        full[r:r + 3, :p] = np.sqrt(w[i]) * J[i] / sigma_c
        full[r:r + 3, p + 3 * g:p + 3 * g + 3] = -np.sqrt(w[i]) * np.eye(3) / sigma_c
        r += 3
    x = tool(p0)
    gr = np.array([gi[str(g)] for g in campaign.group[rows]])
    means = np.array([x[gr == g].mean(0) for g in range(G)])
    for _, a, b, _ in campaign.spacing_pairs():
        u = means[gi[a]] - means[gi[b]]
        u /= np.linalg.norm(u)
        full[r, p + 3 * gi[a]:p + 3 * gi[a] + 3] = u / sigma_s
        full[r, p + 3 * gi[b]:p + 3 * gi[b] + 3] = -u / sigma_s
        r += 1
    F = full[:r].T @ full[:r]
    S = F[:p, :p] - F[:p, p:] @ np.linalg.solve(F[p:, p:], F[p:, :p])
    return S


def test_coupled_schur_complement_equals_the_full_fisher_matrix(panda):
    model, campaign = panda
    blk, _ = D.contact_blocks_from_campaign(model, campaign, 0.2, 0.01, prior=False)
    assert blk.coupling is not None and blk.prior is None
    rng = np.random.default_rng(0)
    w = rng.uniform(0.2, 1.0, blk.n)
    got = D.design(blk, w, np.zeros(0)).S
    want = _full_fisher_schur(model, campaign, w, 0.2, 0.01)
    assert np.allclose(got, want, rtol=1e-5, atol=1e-6 * np.abs(want).max())
    # the spacings add information: without the coupling S is strictly smaller
    blk0, _ = D.contact_blocks_from_campaign(model, campaign, 0.2, 0.01, prior=False)
    blk0.coupling = None
    gap = np.linalg.eigvalsh(got - D.design(blk0, w, np.zeros(0)).S)
    assert gap.min() > -1e-8 * np.abs(got).max() and gap.max() > 1.0


def test_prior_precision_is_the_models_declared_sds(panda):
    model, campaign = panda
    blk, _ = D.contact_blocks_from_campaign(model, campaign)
    sd_file = np.array([model.prior.get(n, np.inf) for n in blk.names])
    # decision units: mm and mrad; the prior sds are in mm and deg; a parameter the model
    # declares no sd for (the tool's) is flat, as in the solve
    sd_dec = np.where(blk.x_to_file != 1.0, np.radians(sd_file) * 1e3, sd_file)
    assert np.isinf(sd_file).sum() >= 1
    assert np.allclose(np.diag(blk.prior), 1 / sd_dec ** 2, rtol=1e-12)
    assert np.count_nonzero(blk.prior - np.diag(np.diag(blk.prior))) == 0


def test_low_rank_gains_with_coupled_centres_equal_a_recomputation(panda):
    model, campaign = panda
    blk, _ = D.contact_blocks_from_campaign(model, campaign)
    blk.Q = D.design(blk, np.ones(blk.n), np.zeros(0)).S / blk.n
    rng = np.random.default_rng(1)
    sel = np.zeros(blk.n, bool)
    sel[rng.choice(blk.n, 30, replace=False)] = True
    d = D.design(blk, sel * 1.0, np.zeros(0))
    for crit in ("ds", "task"):
        out, inside = np.flatnonzero(~sel)[:15], np.flatnonzero(sel)[:15]
        for idx, sign in ((out, +1), (inside, -1)):
            fast = _lowrank(blk, d, idx, sign, crit, blk.Q)
            slow = _scratch_gain(blk, sel, np.zeros(0, bool), idx, sign, crit, blk.Q)
            assert np.allclose(fast, slow, rtol=1e-6, atol=1e-9), crit


def test_choice_is_valid_beats_random_and_respects_its_bound(panda):
    model, campaign = panda
    ch = choose_rows(model, campaign, 24, random_draws=30, seed=2)
    r = ch.report
    sub = ch.campaign
    contact = sub.kind == "contact"
    assert contact.sum() == 24
    counts = [int(np.sum(sub.group[contact] == g)) for g in sub.contact_groups]
    assert min(counts) >= MIN_CONTACT_ROWS
    sub.validate(model.n_joints)  # a campaign the solve takes
    kept = set(sub.contact_groups)
    want_sp = [i for i, a, b, _ in campaign.spacing_pairs() if a in kept and b in kept]
    assert int(np.sum(sub.kind == "spacing")) == len(want_sp) == r["spacings_kept"]
    # traceable: each kept row is the original row with that line
    assert r["source_lines"] == [int(x) for x in campaign.line[ch.rows]]
    assert np.array_equal(sub.q, campaign.q[ch.rows], equal_nan=True)
    # the relaxed bound is an upper bound; the choice beats the best of 30 random subsets
    assert r["value"] <= r["bound"] + 1e-9
    assert r["value"] > r["random"]["best"]
    assert r["equivalent_random_rows"] is None or r["equivalent_random_rows"] > 24
    # task: -value is the mean predicted variance in units of sigma^2
    assert r["predicted_rms_mm"] == pytest.approx(0.2 * np.sqrt(-r["value"]), rel=1e-12)


def test_random_subsets_keep_two_rows_per_used_socket():
    rng = np.random.default_rng(0)
    group = np.repeat(np.arange(12), [30, 2, 5, 40, 3, 3, 20, 7, 2, 9, 11, 4])
    for k in (5, 9, 17, 40):
        sel = random_subset(group, k, 2, rng)
        assert len(sel) == len(set(sel)) == k
        cnt = np.bincount(group[sel])
        assert np.all((cnt == 0) | (cnt >= 2))


def test_chosen_rows_predict_held_out_rows_better_than_random_ones(panda):
    """Ground truth: on a simulated arm with known deviations, the parameters fitted on the
    chosen rows predict every recorded row's contact point (relative to its socket) better
    than those fitted on the median random subset of the same size."""
    from symcal.fit.identify import Identification, SolveOptions
    from symcal.sim.truth import random_deviations

    model, _ = panda
    truth = random_deviations(model, np.random.default_rng(5))
    true_model = model.with_deviations(truth)
    camp = synthetic_contact_campaign(true_model, n_positions=4, rows=30, seed=8, sigma=0.02)
    T_true = Chain(true_model).tool_pose(camp.q)[:, :3, 3]

    def error(sub):
        r = Identification(model, sub).solve(SolveOptions())
        T = Chain(model.with_deviations(r.deviations())).tool_pose(camp.q)[:, :3, 3]
        e = T - T_true
        rows = camp.kind == "contact"
        g = camp.group
        for s in camp.contact_groups:  # relative to the socket: the centre is a nuisance
            e[g == s] -= e[g == s].mean(0)
        return float(np.sqrt(np.mean(np.sum(e[rows] ** 2, 1))))

    ch = choose_rows(model, camp, 20, random_draws=0)
    cand = np.flatnonzero(camp.kind == "contact")
    gid = {s: i for i, s in enumerate(camp.contact_groups)}
    grp = np.array([gid[str(s)] for s in camp.group[cand]])
    rng = np.random.default_rng(4)
    rand = []
    for _ in range(9):
        rows = cand[random_subset(grp, 20, 2, rng)]
        kept = set(map(str, camp.group[rows]))
        sp = [i for i, a, b, _ in camp.spacing_pairs() if a in kept and b in kept]
        rand.append(error(camp.subset(np.sort(np.r_[rows, sp]).astype(int))))
    assert error(ch.campaign) < np.median(rand)


@pytest.fixture()
def recorded(tmp_path, panda):
    model, campaign = panda
    from symcal.kinematics.model_toml import model_to_toml

    model_to_toml(model, tmp_path / "panda.toml")
    campaign_to_csv(campaign, tmp_path / "rec.csv")
    return tmp_path


def test_cli_choose_from_writes_a_traceable_subset(recorded, capsys):
    d = recorded
    assert main(["plan", "--model", str(d / "panda.toml"), "--choose-from", str(d / "rec.csv"),
                 "--rows", "20", "--out", str(d / "sub.csv"), "--random-draws", "10",
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "20 of 200 contact rows" in out and "random subset needs about" in out
    sub = campaign_from_csv(d / "sub.csv", 7)
    rec = campaign_from_csv(d / "rec.csv", 7)
    text = (d / "sub.csv").read_text().splitlines()
    lines = [int(x) for x in text[1].split(": ", 1)[1].split(",")]
    by_line = {int(line): i for i, line in enumerate(rec.line)}
    assert len(lines) == sub.n_rows
    for k, line in enumerate(lines):  # the comment names each row's line in the original
        i = by_line[line]
        assert sub.kind[k] == rec.kind[i] and sub.group[k] == rec.group[i]
        assert np.array_equal(sub.q[k], rec.q[i], equal_nan=True)


def _err(capsys):
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("symcal: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("args, needles", [
    (["--rows", "500"], ["--rows 500", "only 200 contact rows"]),
    (["--rows", "1"], ["--rows 1", "at least 2"]),
    ([], ["--rows K"]),
    (["--rows", "20", "--augment", "rec.csv"], ["--augment"]),
])
def test_bad_choose_input_is_one_line(recorded, capsys, args, needles):
    d = recorded
    args = [a if a != "rec.csv" else str(d / a) for a in args]
    code = main(["plan", "--model", str(d / "panda.toml"), "--choose-from", str(d / "rec.csv"),
                 *args, "--out", str(d / "sub.csv"), "--quiet"])
    assert code == 2
    line = _err(capsys)
    for n in needles:
        assert n in line, line
    assert not (d / "sub.csv").exists()


def test_choose_from_a_campaign_without_candidate_rows_is_refused(recorded, capsys):
    d = recorded
    (d / "gauge.csv").write_text(
        "kind,group,q1,q2,q3,q4,q5,q6,q7,x,y,z,length\n"
        "distance,D1,0,0,0,-90,0,90,0,0,0,0,100\n"
        "distance,D1,10,0,0,-90,0,90,0,0,0,0,100\n")
    code = main(["plan", "--model", str(d / "panda.toml"), "--choose-from", str(d / "gauge.csv"),
                 "--rows", "2", "--out", str(d / "sub.csv"), "--quiet"])
    assert code == 2
    assert "no contact or point rows" in _err(capsys)
    assert not (d / "sub.csv").exists()


def test_rows_without_choose_from_is_refused(recorded, capsys):
    d = recorded
    code = main(["plan", "--model", "tx60", "--rows", "20", "--out", str(d / "p.csv")])
    assert code == 2 and "--choose-from" in _err(capsys)


def test_choice_from_a_camera_campaign_keeps_every_distance_pair(clean_campaign):
    from symcal.kinematics.model_toml import load_model
    from symcal.measurements.campaign import MIN_POINT_ROWS

    model = load_model("tx60")
    camp, _ = clean_campaign
    ch = choose_rows(model, camp, 40, random_draws=20, seed=1)
    sub, r = ch.campaign, ch.report
    pts = sub.kind == "point"
    assert r["kind"] == "point" and pts.sum() == 40
    assert min(int(np.sum(sub.group[pts] == g)) for g in sub.sphere_groups) >= MIN_POINT_ROWS
    assert len(sub.distance_pairs) == len(camp.distance_pairs) == r["distance_pairs_kept"]
    sub.validate(model.n_joints)
    assert r["random"]["median"] < r["value"] <= r["bound"] + 1e-9
