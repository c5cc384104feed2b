"""An arm on a linear rail from its URDF, calibrated with a tracker: the truth by yourdfpy.

The ROS-style arm (UR5 geometry) on a 2 m rail written into its URDF (a
prismatic joint, its origin and the carriage's mount off the axes). The truth
is that URDF with every moving joint's origin perturbed in the file (0.3 mm,
0.05 deg per coordinate, the rail's too: its axis turns with it), its rows
measured by yourdfpy's FK (the rail's value in metres), a 2-target nest seen
from two stations, 0.02 mm + 5 ppm noise, 60 poses per station and 30 more
held out. Every parameter must be within 3.5 std of the truth (about 20
parameters: a 3-std excursion is a one-in-twenty draw), and the held-out
position error over the truth's own within three standard errors of what a
least-squares fit of p unknowns on N residuals predicts, ``sqrt(1 + p / N)``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from symcal.fit.tracker import TrackerIdentification
from symcal.kinematics.chain import Chain
from symcal.robots.urdf import model_from_urdf, urdf_fk
from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                target_nest, tracker_campaign_from_flanges)
from symcal.use.tracker_eval import tracker_position_errors

ROS_ARM = Path(__file__).parent / "data" / "urdf_zoo" / "ros_arm.urdf"
RAIL = ('<link name="world"/><link name="carriage"/><joint name="rail_joint" type="prismatic">'
        '<parent link="world"/><child link="carriage"/><origin xyz="0.2 -0.1 0.3" '
        'rpy="0.01 0 0.3"/><axis xyz="1 0 0"/><limit lower="0" upper="2.0" effort="1" '
        'velocity="1"/></joint><joint name="mount" type="fixed"><parent link="carriage"/>'
        '<child link="base_link"/><origin xyz="0 0 0.05" rpy="0 0 1.2"/></joint>')


def _perturbed(path, out, rng, mm=0.3, deg=0.05):
    tree = ET.parse(path)
    for j in tree.getroot().iter("joint"):
        o = j.find("origin")
        if j.get("type") in ("revolute", "continuous", "prismatic") and o is not None:
            for key, sd in (("xyz", mm * 1e-3), ("rpy", np.radians(deg))):
                v = np.array([float(x) for x in o.get(key, "0 0 0").split()])
                o.set(key, " ".join(repr(float(x)) for x in v + rng.normal(0, sd, 3)))
    tree.write(out)
    return out


def test_arm_on_a_rail_from_its_urdf_recovers_the_perturbed_urdf(tmp_path):
    text = ROS_ARM.read_text()
    k = text.index('<link name="base_link"')
    urdf = tmp_path / "rail_arm.urdf"
    urdf.write_text(text[:k] + RAIL + text[k:])
    rng = np.random.default_rng(0)
    bad = _perturbed(urdf, tmp_path / "truth.urdf", rng)
    nominal, ch = model_from_urdf(urdf, "tool0")
    true, _ = model_from_urdf(bad, "tool0")
    assert ch.joints[0] == "rail_joint" and nominal.prismatic[0] and not any(nominal.prismatic[1:])
    n_st, per, n_tg = 2, 90, 2
    q = random_joint_angles(nominal, per * n_st, rng)
    assert np.ptp(q[:, 0]) > 1000.0  # the rail moves over most of its 2 m
    T_tip = urdf_fk(bad, "tool0", q)  # yourdfpy, the rail in metres
    stations, offsets = place_stations(n_st, 2500.0, rng), target_nest(n_tg, rng)
    c = tracker_campaign_from_flanges(q, T_tip, stations, offsets, TrackerSettings(), rng,
                                      station_of=np.repeat(np.arange(n_st), per))
    train = (np.arange(c.n_rows) // n_tg) % per < 60
    r = TrackerIdentification(nominal, c.subset(np.flatnonzero(train))).solve()
    assert r.verdict == "calibrated", r.verdict_reason
    assert "d2" in r.parameters or "alpha1" in r.parameters  # the rail's link is fitted
    z = {}
    for n, e in r.parameters.items():
        d = e["identified"] - true.value(n)
        z[n] = abs((d + 180.0) % 360.0 - 180.0 if nominal.is_angle(n) else d) / e["std"]
    assert max(z.values()) < 3.5, sorted(z.items(), key=lambda kv: -kv[1])[:3]
    held = c.subset(np.flatnonzero(~train))
    fit = tracker_position_errors(nominal.with_deviations(r.deviations()), r.instruments, held)
    F = np.linalg.inv(Chain(true).flange_pose(q[:1])[0]) @ T_tip[0]  # tip in the MDH flange
    truth = {"stations": {f"S{i + 1}": {"rotation": R, "translation_mm": t}
                          for i, (R, t) in enumerate(stations)},
             "targets": {f"T{j + 1}": {"offset_mm": F[:3, :3] @ o + F[:3, 3]}
                         for j, o in enumerate(offsets)}}
    own = tracker_position_errors(true, truth, held)
    ratio = float(np.sqrt(np.mean(fit ** 2) / np.mean(own ** 2)))
    p = len(r.parameters) + 6 * n_st + 3 * n_tg
    expected, se = np.sqrt(1 + p / (3 * train.sum())), 1 / np.sqrt(2 * 3 * held.n_rows)
    assert abs(ratio - expected) < 3 * se and ratio < 1.10, (ratio, expected, se)


@pytest.mark.parametrize("axis, out", [("1 0 0", {"theta1", "d1", "a1", "d2"}),
                                       ("0 0 1", {"theta1", "d1", "a1", "theta2", "d2"})])
def test_the_selection_decides_a_prismatic_joint_numerically(tmp_path, axis, out):
    """A rail (horizontal) and a lift (vertical, parallel to the arm's first axis, as
    TIAGo's torso): no rule per joint type, the rank decides. With free sockets the whole
    arm's rigid motion is unseen: the travel's zero offset ``d1`` and the line's position
    (``a1``, ``d2``) are translations; about a lift the first arm joint's zero ``theta2``
    is a rotation that commutes with it. The rail's angle to the arm (``alpha1``) is seen."""
    from symcal.analysis.selection import select_identified, synthetic_contact_campaign

    text = ROS_ARM.read_text()
    k = text.index('<link name="base_link"')
    urdf = tmp_path / "rail_arm.urdf"
    urdf.write_text(text[:k] + RAIL.replace('<axis xyz="1 0 0"/>', f'<axis xyz="{axis}"/>')
                    + text[k:])
    model, _ = model_from_urdf(urdf, "tool0")
    assert "d1" in model.identified  # a prismatic joint's zero offset is a candidate
    c = synthetic_contact_campaign(model, n_positions=3, rows=12)
    sel, b = select_identified(model, c, n_generic=1)
    left_out = set(model.identified) - set(sel.identified)
    assert out <= left_out and left_out <= out | {"alpha6", "theta6", "a8", "d8"}, left_out
    assert {"alpha1", "beta1"} & set(sel.identified)
    from symcal.analysis.richer import richer_candidates
    assert out <= set(richer_candidates(sel))  # the richer check offers them again


def test_a_lift_leaves_the_rotation_it_commutes_with_to_the_station(tmp_path):
    """Every candidate of an arm on a lift (``urdf import --all``): the first arm joint turns
    about an axis parallel to the lift, which moves the arm as a station's rotation does, so
    tracker rows cannot see ``theta2`` whatever the poses. The solve leaves it out with the
    structural ones (measured by the elimination at random joint values, no rule per joint
    type) and is ``calibrated``; on the rail (a horizontal axis) ``theta2`` stays."""
    from symcal.fit.tracker import absorbed_numerically

    text = ROS_ARM.read_text()
    k = text.index('<link name="base_link"')
    for axis, seen in (("0 0 1", False), ("1 0 0", True)):
        urdf = tmp_path / f"arm_{axis[0]}.urdf"
        urdf.write_text(text[:k] + RAIL.replace('<axis xyz="1 0 0"/>', f'<axis xyz="{axis}"/>')
                        + text[k:])
        model, _ = model_from_urdf(urdf, "tool0")
        rng = np.random.default_rng(1)
        q = random_joint_angles(model, 60, rng)
        T_tip = urdf_fk(urdf, "tool0", q)
        c = tracker_campaign_from_flanges(q, T_tip, place_stations(1, 2500.0, rng),
                                          target_nest(2, rng), TrackerSettings(), rng)
        assert ("theta2" not in absorbed_numerically(model, c)) == seen
        if not seen:
            r = TrackerIdentification(model, c).solve()
            assert "theta2" not in r.parameters and r.verdict == "calibrated", r.verdict_reason
