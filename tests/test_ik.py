import numpy as np
import pytest

from symcal.errors import ModelError
from symcal.kinematics.ik import BRANCHES, IK


@pytest.fixture(scope="module")
def ik(chain):
    return IK(chain)


def regular_poses(model, rng, n):
    """Joint vectors away from the three singularities of the TX60."""
    lim = model.limits
    q = rng.uniform(0.8 * lim[:, 0], 0.8 * lim[:, 1], (4 * n, 6))
    ok = (np.abs(np.sin(np.radians(q[:, 4]))) > 0.2) & (np.abs(np.cos(np.radians(q[:, 2]))) > 0.2)
    return q[ok][:n]


def angdiff(a, b):
    return np.abs((a - b + 180.0) % 360.0 - 180.0)


def test_nominal_has_eight_labelled_branches(model, chain, ik):
    q = np.array([[10.0, 20.0, 80.0, 30.0, 40.0, 50.0]])
    res = ik.solve(chain.tool_pose(q))
    assert res.labels == BRANCHES and len(set(BRANCHES)) == 8
    # Every branch exists for this pose if joint limits are ignored; check the closed form.
    q0 = ik.nominal_flange(chain.flange_pose(q))
    assert np.all(np.isfinite(q0))
    T_all = chain.flange_pose(np.degrees(q0[0]))
    np.testing.assert_allclose(T_all, np.repeat(chain.flange_pose(q), 8, 0), atol=1e-9)
    # The branches are distinct joint vectors.
    d = angdiff(np.degrees(q0[0])[:, None], np.degrees(q0[0])[None]).max(-1)
    assert np.all(d[~np.eye(8, dtype=bool)] > 1e-3)


def test_round_trip_on_actual_parameters(model, chain, ik, rng):
    q = regular_poses(model, rng, 100)
    p = model.nominal_vector()
    p[model.identified_index] += rng.normal(0, 0.2, len(model.identified))
    T = chain.tool_pose(q, p)
    res = ik.solve(T, p)
    assert res.ok.any(axis=1).all()
    assert np.nanmax(res.position_error[res.ok]) <= 1e-9
    assert np.nanmax(res.rotation_error[res.ok]) <= 1e-9
    # Independent check of every returned branch: forward kinematics again.
    for i in range(len(q)):
        Ti = chain.tool_pose(res.q[i][res.ok[i]], p)
        np.testing.assert_allclose(Ti, np.repeat(T[i:i + 1], len(Ti), 0), atol=1e-9)
    # The joint vector that produced the pose is one of the branches.
    found = np.nanmin(angdiff(res.q, q[:, None, :]).max(-1), axis=1)
    assert np.all(found < 1e-6)
    # Joint limits are respected.
    lo, hi = model.limits[:, 0], model.limits[:, 1]
    qq = res.q[res.ok]
    assert np.all((qq >= lo - 1e-9) & (qq <= hi + 1e-9))


def test_unreachable_targets_fail_explicitly(chain, ik):
    T = np.repeat(np.eye(4)[None], 3, 0)
    T[0, :3, 3] = [2000.0, 0, 0]      # beyond reach
    T[1, :3, 3] = [0.0, 0.0, 5000.0]  # beyond reach
    T[2] = chain.tool_pose(np.array([[0.0, 20.0, 80.0, 0.0, 40.0, 0.0]]))[0]
    res = ik.solve(T)
    assert not res.ok[0].any() and not res.ok[1].any()
    assert res.reason(0, 0) == "unreachable"
    assert np.all(np.isnan(res.q[:2]))
    assert res.ok[2].any()


def test_joint_limits_reported(model, chain, ik):
    # q2 = 120 deg is inside the +-127.5 limit; its mirror branches fall outside.
    T = chain.tool_pose(np.array([[0.0, 120.0, 30.0, 0.0, 60.0, 0.0]]))
    res = ik.solve(T)
    assert res.ok[0].any()
    assert (res.status[0] == 2).any()


def test_non_spherical_wrist_is_refused(model):
    from symcal.kinematics.chain import Chain
    bad = model.with_deviations({"a5": 10.0})
    with pytest.raises(ModelError, match="a4 = a5 = a6 = 0"):
        IK(Chain(bad))


def test_exactly_singular_wrist_does_not_raise(model, chain):
    """q5 = 0 makes the refinement's J^T J exactly singular; it must still solve (it raised
    LinAlgError before the damping was made relative to the scale of J^T J)."""
    from symcal.kinematics.ik import IK

    q = np.array([[43.28416914572132, -30.342391161347102, -43.05041317187621,
                   20.40742191779232, 0.0, -39.95364854612734]])
    T = chain.tool_pose(q)
    res = IK(chain).solve(T)
    assert res.ok.any()
    best = np.nanmin(np.where(res.ok, res.position_error, np.nan))
    assert best < 1e-8
