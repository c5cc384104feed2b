import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from symcal.kinematics.reference import fk_numpy


def test_zero_pose_analytic(model, chain):
    T = chain.flange_pose(np.zeros((1, 6)))[0]
    # Straight up: z = a2 + d4 + d6, lateral offset d3 along y.
    np.testing.assert_allclose(T[:3, 3], [0.0, 20.0, 290 + 310 + 70], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    Tt = chain.tool_pose(np.zeros((1, 6)))[0]
    c, s = np.cos(np.radians(70)), np.sin(np.radians(70))
    np.testing.assert_allclose(Tt[:3, 3], [-63.5121 * c, 20 - 63.5121 * s, 670], atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(q=arrays(float, (7, 6), elements=st.floats(-270, 270)),
       dp=arrays(float, 35, elements=st.floats(-2, 2)))
def test_chain_matches_numpy_reference(model, chain, q, dp):
    p = model.nominal_vector() + dp
    for fun, tool in ((chain.tool_pose, True), (chain.flange_pose, False)):
        T = fun(q, p)
        T_ref = fk_numpy(np.radians(q), chain.internal(p), tool=tool)
        np.testing.assert_allclose(T, T_ref, rtol=0, atol=1e-9)


def test_beta_is_hayati_rotation_about_y(model, chain):
    """beta2 rotates link 2's end about its y axis: the elbow moves along -z2 x a2."""
    q = np.zeros((1, 6))
    p = model.nominal_vector()
    p2 = model.with_deviations({"beta2": 0.1}).nominal_vector()
    T0, T1 = chain.flange_pose(q, p)[0], chain.flange_pose(q, p2)[0]
    assert np.linalg.norm(T1[:3, 3] - T0[:3, 3]) > 0.1  # beta2 moves the flange
    R_ref = fk_numpy(np.radians(q), chain.internal(p2), tool=False)[0]
    np.testing.assert_allclose(T1, R_ref, atol=1e-12)


def test_tool_is_flange_times_tool_link(model, chain, rng):
    q = rng.uniform(-150, 150, (10, 6))
    p = model.nominal_vector() + rng.normal(0, 0.3, 35)
    np.testing.assert_allclose(chain.tool_pose(q, p), chain.flange_pose(q, p) @ chain.tool_transform(p),
                               atol=1e-10)
