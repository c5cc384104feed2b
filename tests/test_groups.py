"""Groups, not only rows (symcal.fit.groups): the shift statistic against its analytic
null and a known step, and a plate that moved named (and a clean campaign not) against the
simulated truth."""

from pathlib import Path

import numpy as np
import pytest

from symcal.fit.groups import shift_statistic

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
needs_data = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")


def _shift_by_loop(e):
    """The shift statistic split by split, from the two segments' means (independent of the
    cumulative sums symcal uses)."""
    n, dim = e.shape
    best = 0.0
    for k in range(5, n - 4):
        d = e[k:].mean(0) - e[:k].mean(0)
        between = float(d @ d) * k * (n - k) / n
        within = (np.sum((e - e.mean(0)) ** 2) - between) / (dim * (n - 2))
        best = max(best, between / within)
    return best


def test_shift_statistic_by_loop_null_and_known_step():
    rng = np.random.default_rng(0)
    for n, dim in ((30, 3), (11, 2), (57, 3)):
        e = rng.normal(size=(n, dim))
        assert shift_statistic(e) == pytest.approx(_shift_by_loop(e), rel=1e-12)
    # independent rows: a chi-square(3) at each split, its maximum over the splits
    t = np.array([shift_statistic(rng.normal(size=(30, 3))) for _ in range(600)])
    assert np.all(t >= 0) and 5.6 <= np.median(t) <= 7.1  # 6.33 in 2,000 draws
    # a step of 0.3 mm halfway at 0.05 mm noise: n/4 |d|^2 / sigma^2 = 270 (+ chi2(3))
    e = rng.normal(0, 0.05, (30, 3))
    e[15:, 0] += 0.3
    assert 200 < shift_statistic(e) < 360


def test_shift_null_is_calibrated_under_drifting_rows():
    """Rows whose coordinates drift (AR(1), lag-1 correlation 0.4, as model error does in a
    hand-guided order): lag1_correlation measures it, and the normal score under the null at
    that correlation exceeds its 1% and 0.1% points (2.326, 3.090) as often as it should,
    the 0.1% in the fitted tail, in 20,000 fresh draws (binomial 3 sd: +-0.21%, +-0.067%);
    the null of independent rows, which ignores the drift, would call far more of them
    shifts."""
    from scipy.signal import lfilter

    from symcal.fit.groups import _normal_score, _null_shift, _shift_max, lag1_correlation

    rng = np.random.default_rng(7)
    rho, s = 0.4, np.sqrt(1 - 0.4 ** 2)
    w = rng.standard_normal((20000, 30, 3))
    w[:, 0] /= s
    x = lfilter([s], [1.0, -rho], w, axis=1)
    assert lag1_correlation(x[:100].reshape(-1, 3)) == pytest.approx(rho, abs=0.03)
    null = _null_shift(30, 3, rho)
    z = np.array([_normal_score(t, null) for t in _shift_max(x)])
    assert abs(np.mean(z > 2.326) - 0.01) < 0.0021
    assert abs(np.mean(z > 3.090) - 0.001) < 0.00067
    white = _null_shift(30, 3, 0.0)
    assert np.mean([_normal_score(t, white) > 3.090 for t in _shift_max(x[:2000])]) > 0.01
    assert abs(_normal_score(float(np.median(null)), null)) < 0.05


def _common_by_grid(ea, eb):
    """The common-step statistic of two sockets over every pair of splits, from the
    segments' sums (independent of symcal's coordinate ascent)."""
    best, n, dim = 0.0, len(ea) + len(eb), ea.shape[1]
    ss = np.sum((ea - ea.mean(0)) ** 2) + np.sum((eb - eb.mean(0)) ** 2)
    for ka in range(5, len(ea) - 4):
        for kb in range(5, len(eb) - 4):
            c = (ea[ka:] - ea.mean(0)).sum(0) + (eb[kb:] - eb.mean(0)).sum(0)
            w = ka * (len(ea) - ka) / len(ea) + kb * (len(eb) - kb) / len(eb)
            between = float(c @ c) / w
            best = max(best, between / ((ss - between) / (dim * (n - 3))))
    return best


def test_common_shift_statistic_against_the_grid_and_a_known_slip():
    """A plate position's statistic (one step vector common to its sockets): one socket is
    the group's own statistic; for two, the coordinate ascent reaches the maximum over every
    pair of splits in most draws and never exceeds it; a slip of 0.3 mm in both sockets (the
    same vector) scores about its analytic size, n/4 |d|^2 / sigma^2 summed over the
    sockets, far above either socket alone; and steps of opposite sign, which no rigid plate
    makes, score less than the sum of the sockets' own."""
    from symcal.fit.groups import common_shift_statistic

    rng = np.random.default_rng(3)
    e = rng.normal(size=(30, 3))
    assert common_shift_statistic([e]) == pytest.approx(shift_statistic(e), rel=1e-12)
    hits = 0
    for _ in range(40):
        ea, eb = rng.normal(size=(30, 3)), rng.normal(size=(37, 3))
        t, grid = common_shift_statistic([ea, eb]), _common_by_grid(ea, eb)
        assert t <= grid * (1 + 1e-12)
        hits += t == pytest.approx(grid, rel=1e-9)
    assert hits >= 28  # 82% of 2,000 draws
    d = np.array([0.2, -0.2, 0.1])
    ea, eb = rng.normal(0, 0.05, (30, 3)), rng.normal(0, 0.05, (30, 3))
    ea[15:] += d
    eb[15:] += d
    analytic = 2 * 30 / 4 * float(d @ d) / 0.05 ** 2  # 540
    t = common_shift_statistic([ea, eb])
    assert 0.8 * analytic < t < 1.2 * analytic
    assert t > 1.6 * max(shift_statistic(ea), shift_statistic(eb))
    eb[15:] -= 2 * d
    assert common_shift_statistic([ea, eb]) < 0.5 * (shift_statistic(ea) + shift_statistic(eb))


def test_common_shift_null_is_calibrated_under_drifting_rows():
    """Two sockets' rows AR(1) at lag-1 correlation 0.5, independent of each other: the
    normal score under the position's null exceeds its 1% and 0.1% points as often as it
    should, in 10,000 fresh draws (binomial 3 sd: +-0.30%, +-0.095%)."""
    from scipy.signal import lfilter

    from symcal.fit.groups import _common_shift_max, _normal_score, _null_common_shift

    rng = np.random.default_rng(11)
    rho, s = 0.5, np.sqrt(1 - 0.5 ** 2)
    Es = []
    for n in (30, 34):
        w = rng.standard_normal((10000, n, 3))
        w[:, 0] /= s
        Es.append(lfilter([s], [1.0, -rho], w, axis=1))
    null = _null_common_shift([30, 34], 3, rho)
    z = np.array([_normal_score(t, null) for t in _common_shift_max(Es)])
    assert abs(np.mean(z > 2.326) - 0.01) < 0.0030
    assert abs(np.mean(z > 3.090) - 0.001) < 0.00095


@needs_data
def test_a_moved_plate_is_named_and_a_clean_campaign_is_not():
    """A perturbed Panda, 5 plate positions, 0.05 mm seating noise. Clean: no group named,
    every socket kept. The plate of P3 slips by 0.3 mm halfway through each socket's rows:
    P3 (and nothing else) is named and left out, and the fit without it is as good as the
    clean one (contact RMS within 10%)."""
    from symcal.analysis.selection import select_identified, synthetic_contact_campaign
    from symcal.fit.identify import Identification
    from symcal.kinematics.chain import Chain
    from symcal.robots.urdf import model_from_urdf

    model = select_identified(model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")[0])[0]
    rng = np.random.default_rng(3)
    true = model.with_deviations({n: rng.normal(0, 0.05 if model.is_angle(n) else 0.2)
                                  for n in model.identified})
    c = synthetic_contact_campaign(true, n_positions=5, rows=24, seed=4, sigma=0.05)
    clean = Identification(model, c).solve()
    assert "rejected_groups" not in clean.residuals
    assert {f"P{p}/{h}" for p in range(1, 6) for h in (0, 1)} <= set(clean.spheres)
    T = Chain(true).tool_pose(np.nan_to_num(c.q))
    xyz = np.array(c.xyz)
    d = np.array([0.2, -0.2, 0.1])
    d *= 0.3 / np.linalg.norm(d)
    for h in (0, 1):
        rows = np.flatnonzero(c.group == f"P3/{h}")
        late = rows[len(rows) // 2:]
        xyz[late] = np.einsum("nji,j->ni", T[late, :3, :3], -d)  # the socket at +d
    r = Identification(model, c.with_xyz(xyz)).solve()
    named = r.residuals["rejected_groups"]
    assert [e["name"] for e in named] == ["P3"] and named[0]["groups"] == ["P3/0", "P3/1"]
    assert "P3/0" not in r.spheres and "P2/0" in r.spheres
    rms, rms_clean = r.residuals["contact_rms_mm"], clean.residuals["contact_rms_mm"]
    assert abs(rms / rms_clean - 1) < 0.10


def test_qn_scale_by_hand_and_at_gaussian_data():
    from symcal.fit.groups import qn_scale

    # n = 4: pairwise distances 1, 2, 3, 4, 6, 7; h = 3, the 3rd smallest (3) x 2.2219 x 0.512
    assert qn_scale([0.0, 1.0, 3.0, 7.0]) == pytest.approx(3 * 2.2219 * 0.512, rel=1e-12)
    assert qn_scale([5.0]) == 0.0
    rng = np.random.default_rng(1)
    for n in (5, 8, 12, 18):  # the sd at Gaussian data: mean of 3,000 draws within 3%
        assert abs(np.mean([qn_scale(rng.normal(0, 2.0, n)) for _ in range(3000)]) / 2 - 1) < 0.03


@needs_data
def test_groups_are_judged_at_a_fit_with_joint_error_terms():
    """A geometric model's groups are judged at a fit with the terms JUDGE_TERMS (its contact
    RMS no larger than the geometric fit's, the same rows); a model with terms, or a campaign
    with fewer than MIN_GROUPS groups of each kind, at its own fit."""
    from symcal.analysis.selection import select_identified, synthetic_contact_campaign
    from symcal.fit.groups import JUDGE_TERMS, MIN_GROUPS
    from symcal.fit.identify import Identification
    from symcal.kinematics.terms import Terms, with_terms
    from symcal.robots.urdf import model_from_urdf

    model = select_identified(model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")[0])[0]
    c = synthetic_contact_campaign(model, n_positions=3, rows=20, seed=2, sigma=0.05)
    ident = Identification(model, c)
    r = ident.solve(xyz=c.xyz)
    judge, first = ident.group_judge(r)
    terms = with_terms(model, Terms(*JUDGE_TERMS)).terms
    assert judge is not ident and set(judge.model.terms) == set(terms) and first.success
    assert first.residuals["contact_rms_mm"] <= r.residuals["contact_rms_mm"] * (1 + 1e-6)
    assert first.residuals["rows_rejected"] == r.residuals["rows_rejected"]
    with_t = Identification(judge.model, c)
    assert with_t.group_judge(r) == (with_t, r)
    few = c.subset(np.flatnonzero(np.isin(c.group, ["P1/0", "P1/1", "P2/0"])))
    assert len(set(few.group[few.kind == "contact"])) < MIN_GROUPS  # too few sockets
    small = Identification(model, few)
    assert small.group_judge(r) == (small, r)


@needs_data
def test_auto_compares_its_candidates_without_the_group_the_geometric_fit_left_out():
    """``--nongeometric auto`` on a campaign with a moved plate: the geometric fit names P3;
    every later candidate is solved without it (it crashed: a warm start of the fit without
    P3's centres on the whole campaign), and the chosen result names P3 and records the
    whole campaign it was given."""
    from symcal.analysis.nongeometric import solve_nongeometric
    from symcal.analysis.selection import select_identified, synthetic_contact_campaign
    from symcal.fit.belongs import solved_on
    from symcal.fit.identify import SolveOptions
    from symcal.kinematics.chain import Chain
    from symcal.robots.urdf import model_from_urdf

    model = select_identified(model_from_urdf(MUKCA / "urdf" / "panda.urdf", "ball_link")[0])[0]
    rng = np.random.default_rng(3)
    true = model.with_deviations({n: rng.normal(0, 0.05 if model.is_angle(n) else 0.2)
                                  for n in model.identified})
    c = synthetic_contact_campaign(true, n_positions=5, rows=24, seed=4, sigma=0.05)
    T = Chain(true).tool_pose(np.nan_to_num(c.q))
    xyz = np.array(c.xyz)
    d = np.array([0.2, -0.2, 0.1]) * 0.3 / np.linalg.norm([0.2, -0.2, 0.1])
    for h in (0, 1):
        late = np.flatnonzero(c.group == f"P3/{h}")[12:]
        xyz[late] = np.einsum("nji,j->ni", T[late, :3, :3], -d)
    c = c.with_xyz(xyz)
    m, r = solve_nongeometric(model, c, SolveOptions(), "auto")
    assert r.success and [e["name"] for e in r.residuals["rejected_groups"]][:1] == ["P3"]
    assert "P3/0" not in r.spheres and len(r.solver["nongeometric"]["candidates"]) >= 2
    assert r.solver["solved_on"] == solved_on(m, c)
    lines = set(int(v) for v in c.line[np.isin(c.group, ["P3/0", "P3/1"])])
    assert lines <= set(r.residuals["rejected_lines"])
