"""Groups, not only rows (symcal.fit.groups): the shift statistic against its analytic
null and a known step, and a plate that moved named (and a clean campaign not) against the
simulated truth."""

from pathlib import Path

import numpy as np
import pytest

from symcal.fit.groups import _null_sd_log_shift, shift_statistic

MUKCA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mukca"
needs_data = pytest.mark.skipif(not MUKCA.is_dir(), reason="../shared/data/mukca not present")


def test_shift_statistic_null_step_and_covariates():
    rng = np.random.default_rng(0)
    # independent rows: a chi-square(3) at each split, its maximum over the splits; the sd
    # of its log is the floor the rule uses
    t = np.array([shift_statistic(rng.normal(size=(30, 3))) for _ in range(600)])
    assert np.all(t >= 0) and 5.6 <= np.median(t) <= 7.1  # 6.33 in 2,000 draws
    assert abs(np.std(np.log(t)) - _null_sd_log_shift(30, 1)) < 0.05
    # a step of 0.3 mm halfway at 0.05 mm noise: n/4 |d|^2 / sigma^2 = 270 (+ chi2(3))
    e = rng.normal(0, 0.05, (30, 3))
    e[15:, 0] += 0.3
    assert 200 < shift_statistic(e) < 360
    # a drift that is linear in the joint angles is model error, not a move: with the
    # angles it is taken out (the null again), without them it is a large "shift"
    q = np.cumsum(rng.normal(0, 0.05, (30, 7)), 0)  # configurations drifting in time
    drift = rng.normal(size=(30, 3)) * 0.02 + (q - q.mean(0)) @ rng.normal(0, 2.0, (7, 3))
    assert shift_statistic(drift) > 25  # far above the null scan's 99% point
    assert shift_statistic(drift, q) < 18  # the null scan's 99% point (2,000 draws)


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
