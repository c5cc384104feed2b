"""Nothing is TX60-specific outside the model file: a 4-joint robot end to end."""

import numpy as np

from symcal.measurements.campaign import Campaign
from symcal.kinematics.chain import Chain
from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.model_toml import model_from_dict
from symcal.kinematics.reference import fk_numpy

FOUR_JOINTS = {
    "name": "a 4-joint test arm",
    "link": [
        {"theta": 0.0, "d": 250.0, "a": 50.0, "alpha": -90.0, "beta": 0.0, "limits": [-170, 170],
         "identify": ["a", "alpha"]},
        {"theta": 0.0, "d": 0.0, "a": 300.0, "alpha": 0.0, "beta": 0.0, "limits": [-120, 120],
         "identify": ["theta", "a", "alpha", "beta"]},
        {"theta": 0.0, "d": 0.0, "a": 250.0, "alpha": 90.0, "beta": 0.0, "limits": [-150, 150],
         "identify": ["theta", "d", "a", "alpha"]},
        {"theta": 0.0, "d": 80.0, "a": 0.0, "alpha": 0.0, "beta": 0.0, "limits": [-180, 180],
         "identify": ["d"]},
    ],
    "tool": {"theta": 30.0, "d": 0.0, "a": -40.0, "alpha": 0.0, "beta": 0.0,
             "identify": ["theta", "a", "alpha", "beta"]},
}


def test_four_joint_chain_and_noise_free_identification():
    model = model_from_dict(FOUR_JOINTS)
    assert model.n_joints == 4 and len(model.identified) == 15
    chain = Chain(model)
    rng = np.random.default_rng(4)
    truth = {n: rng.normal(0, 0.2 if model.is_angle(n) else 0.5) for n in model.identified}
    p_true = model.with_deviations(truth).nominal_vector()
    # Forward kinematics against the independent numpy implementation.
    q = rng.uniform(-100, 100, (30, 4))
    np.testing.assert_allclose(chain.tool_pose(q, p_true),
                               fk_numpy(np.radians(q), chain.internal(p_true)), atol=1e-9)
    # A campaign built without IK: the camera sees three spheres (off axis too) and
    # measures them exactly; two gauge pairs fix the scale.
    spheres = np.array([[400.0, 100.0, 50.0], [350.0, -150.0, 100.0], [300.0, 50.0, -80.0]])
    kinds, groups, qs, xyz, L = [], [], [], [], []
    for g, c in enumerate(spheres):
        for _ in range(40):
            qq = rng.uniform(-90, 90, 4)
            T = chain.tool_pose(qq[None], p_true)[0]
            kinds.append("point"), groups.append(f"S{g + 1}"), qs.append(qq), L.append(np.nan)
            xyz.append(T[:3, :3].T @ (c - T[:3, 3]))
    for k in range(6):
        qa, qb = rng.uniform(-90, 90, (2, 4))
        Ta, Tb = chain.tool_pose(np.array([qa, qb]), p_true)
        ya, yb = np.array([0.0, 0.0, 150.0]), np.array([1.0, -2.0, 160.0])
        length = np.linalg.norm((Ta[:3, :3] @ ya + Ta[:3, 3]) - (Tb[:3, :3] @ yb + Tb[:3, 3]))
        for qq, y in ((qa, ya), (qb, yb)):
            kinds.append("distance"), groups.append(f"D{k}"), qs.append(qq), xyz.append(y)
            L.append(length)
    campaign = Campaign(np.array(kinds), np.array(groups), np.array(qs), np.array(xyz),
                        np.array(L), np.arange(2, len(kinds) + 2))
    r = Identification(model, campaign).solve(SolveOptions(reject_outliers=False))
    assert r.success
    err = max(abs(r.deviations()[n] - truth[n]) for n in model.identified)
    assert err <= 1e-6
    for g, c in enumerate(spheres):
        np.testing.assert_allclose(r.spheres[f"S{g + 1}"], c, atol=1e-6)


def test_four_joint_redundancy_found_by_analysis():
    """theta4 and the tool's theta are the same rotation (a4 = alpha4 = 0): analysis says so."""
    from symcal.analysis.identifiability import eliminate_nuisance
    from symcal.analysis.base import base_parameters
    model = model_from_dict(FOUR_JOINTS).with_identified(
        list(model_from_dict(FOUR_JOINTS).identified) + ["theta4"])
    chain = Chain(model)
    rng = np.random.default_rng(0)
    q = rng.uniform(-90, 90, (60, 4))
    # Jacobian of the tool frame's position and z axis w.r.t. the identified parameters.
    eps = 1e-6
    idx = model.identified_index
    base = model.nominal_vector()

    def feat(p):
        T = chain.tool_pose(q, p)
        return np.concatenate([T[:, :3, 3].ravel(), 100 * T[:, :3, 2].ravel(), 100 * T[:, :3, 0].ravel()])

    E = np.eye(len(base))
    J = np.column_stack([(feat(base + eps * E[i]) - feat(base - eps * E[i])) / (2 * eps)
                         for i in idx])
    b = base_parameters(eliminate_nuisance(J, len(idx)), list(model.identified), rtol=1e-6)
    assert set(b["redundant"]) == {"theta4"}
    assert b["redundant"]["theta4"] == {"theta5": 1.0} or abs(b["redundant"]["theta4"]["theta5"] - 1) < 1e-6
