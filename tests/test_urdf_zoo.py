"""Robot descriptions nobody here wrote, and URDFs written the way ROS users write them.

The zoo: every URDF and xacro of the ``rtb-data`` package. Every serial chain
from the root to a leaf with at least 3 revolute joints is imported (its
prismatic joints too: torso lifts, fingers), and the FK of the imported MDH
model is checked against yourdfpy's own (its scene graph, read from the whole
text, with its extensions), to 1e-6 mm, on random configurations (a prismatic
joint moved over its limits, in mm; yourdfpy's in metres); a chain with a
floating, planar or mimic joint must be refused in one line naming that joint.

The ROS-style arm (``data/urdf_zoo/ros_arm.urdf`` and its xacro package) has
ros2_control, transmission, gazebo and mujoco blocks with ``<joint name=...>``
elements that are not joints; its variants (a floating, planar or mimic joint
on the chain, a prismatic joint without limits, two parents, two roots, a URDF
in mm) must each be refused by the CLI in one line (exit 2, no traceback)
saying so. A prismatic joint on the chain (the prismatic finger; the elbow made
prismatic; the arm on a rail) imports, exports and imports again to the same FK.
"""

from __future__ import annotations

import io
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from symcal.cli.main import main
from symcal.errors import InputError
from symcal.kinematics.chain import Chain
from symcal.robots.urdf import model_from_urdf, urdf_source

DATA = Path(__file__).parent / "data" / "urdf_zoo"
ROS_ARM = DATA / "ros_arm.urdf"
PACKAGE = DATA / "ros_arm_description"
TOL_MM = 1e-6
#: urdf import without the base-parameter choice, where that is not what a test checks
FAST = ("--all", "--check", "20")
ARM_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
              "wrist_2_joint", "wrist_3_joint"]
rtbdata = pytest.importorskip("rtbdata")
RTB = Path(rtbdata.__file__).parent


def _yourdfpy(text: bytes):
    import yourdfpy

    return yourdfpy.URDF.load(io.BytesIO(text), load_meshes=False, build_scene_graph=True,
                              build_collision_scene_graph=False, load_collision_meshes=False)


def _reference_fk(urdf, tip, names, q_deg, prismatic=None):
    """yourdfpy's tip frames [mm]: the independent implementation. `q_deg` in file units
    (deg; mm for the `prismatic` joints, given to yourdfpy in metres)."""
    out = []
    pr = np.zeros(len(names), bool) if prismatic is None else np.asarray(prismatic, bool)
    for q in np.where(pr, np.asarray(q_deg, float) / 1000.0, np.radians(q_deg)):
        urdf.update_cfg(dict(zip(names, q)))
        T = np.array(urdf.get_transform(tip, urdf.base_link), dtype=float)
        T[:3, 3] *= 1000.0
        out.append(T)
    return np.array(out)


def _fk_error(src, urdf, tip, names, rng, n=10):
    """Largest position [mm] and rotation-entry differences, imported model vs yourdfpy."""
    model, ch = model_from_urdf(src, tip, tool="frame")
    assert ch.joints == names
    pr = ch.prismatic
    lo = np.where(pr, ch.limits[:, 0], np.maximum(ch.limits[:, 0], -180))
    hi = np.where(pr, ch.limits[:, 1], np.minimum(ch.limits[:, 1], 180))
    q = rng.uniform(lo, hi, (n, len(names)))  # a prismatic joint over its whole travel [mm]
    T, R = Chain(model).tool_pose(q), _reference_fk(urdf, tip, names, q, pr)
    point, _ = model_from_urdf(src, tip, tool="point")
    P = Chain(point).tool_pose(q)
    return (max(np.abs(T[:, :3, 3] - R[:, :3, 3]).max(), np.abs(P[:, :3, 3] - R[:, :3, 3]).max()),
            np.abs(T[:, :3, :3] - R[:, :3, :3]).max())


# -- the rtb-data zoo -------------------------------------------------------------------
def _rtb_packages():
    """rtb-data keeps ROS-Industrial's kuka_<arm>_support packages as kuka_description/
    kuka_<arm> and abb_irb140 as abb_irb140_description, without a package.xml."""
    kuka = RTB / "xacro" / "kuka_description"
    out = [f"{d.name}_support={d}" for d in sorted(kuka.glob("kuka_*"))
           if d.is_dir() and d.name != "kuka_resources"]
    return out + [f"abb_irb140={RTB / 'xacro' / 'abb_irb140_description'}"]


def _zoo_files():
    roots = [RTB / "xacro", RTB / "armer_xarm" / "data" / "xacro"]
    return sorted(f for r in roots for f in r.rglob("*")
                  if f.is_file() and f.name.endswith((".urdf", ".xacro")))


#: Why a whole file of rtb-data may be refused: a xacro of macros only (no robot), a
#: package rtb-data does not hold, the first xacro syntax that xacro 2 no longer reads.
FILE_REFUSALS = ("no <link> in <robot>", "ROS package 'lms1xx' not found",
                 "without the xacro: prefix")


@pytest.fixture(scope="module")
def zoo():
    """``{file: {"refused": msg} or {"chains": [row, ...]}}`` of every rtb-data file."""
    from symcal.robots.urdf import expanded_urdf

    rng, packages, out = np.random.default_rng(0), _rtb_packages(), {}
    for f in _zoo_files():
        src = urdf_source(f, package_paths=packages)
        try:
            text = expanded_urdf(src)
        except InputError as exc:
            out[f] = {"refused": str(exc)}
            continue
        urdf = _yourdfpy(text)
        parent = {j.child: j for j in urdf.robot.joints}
        leaves = set(lk.name for lk in urdf.robot.links) - {j.parent for j in urdf.robot.joints}
        rows = []
        for leaf in sorted(leaves):
            path, link = [], leaf
            while link in parent:
                path.insert(0, parent[link])
                link = parent[link].parent
            if sum(j.type in ("revolute", "continuous") for j in path) < 3:
                continue
            names = [j.name for j in path if j.type in ("revolute", "continuous", "prismatic")]
            bad = [j.name for j in path if j.type in ("floating", "planar")
                   or (j.mimic is not None and j.type != "fixed")]
            row = {"tip": leaf, "must_refuse": bad[0] if bad else None,
                   "prismatic": sum(j.type == "prismatic" for j in path)}
            try:
                row["fk_mm"], row["fk_rot"] = _fk_error(src, urdf, leaf, names, rng)
            except InputError as exc:
                row["refused"] = str(exc)
            rows.append(row)
        out[f] = {"chains": rows}
    return out


def test_zoo_every_revolute_and_prismatic_chain_imports_with_yourdfpys_fk(zoo):
    chains = [(f, c) for f, e in zoo.items() for c in e.get("chains", [])]
    moving = [(f, c) for f, c in chains if c["must_refuse"] is None]
    # rtb-data: 73 chains, 58 without a mimic joint, 17 of those through a prismatic one
    assert len(moving) >= 58, len(moving)
    assert sum(c["prismatic"] > 0 for _, c in moving) >= 17, sum(c["prismatic"] > 0 for _, c in moving)
    for f, c in moving:
        assert "refused" not in c, (f.name, c)
        assert c["fk_mm"] < TOL_MM and c["fk_rot"] < 1e-9, (f.name, c)
    print(f"zoo: {len(chains)} chains, {len(moving)} imported, worst FK "
          f"{max(c['fk_mm'] for _, c in moving):.2g} mm")


def test_zoo_every_mimic_chain_is_refused_in_one_line(zoo):
    refused = [(f, c) for f, e in zoo.items() for c in e.get("chains", []) if c["must_refuse"]]
    assert len(refused) >= 12
    for f, c in refused:
        msg = c.get("refused")
        assert msg and "\n" not in msg and repr(c["must_refuse"]) in msg, (f.name, c)
        assert re.search(r"line \d+ of its xacro expansion|line \d+:", msg), msg


def test_zoo_holds_the_named_arms_and_refuses_files_only_for_a_reason(zoo):
    imported = {f.name for f, e in zoo.items()
                if any("fk_mm" in c for c in e.get("chains", []))}
    named = {"irb140.urdf", "irb140.xacro", "kr16_2.urdf", "kr16_2.xacro", "kr120r2500pro.urdf",
             "kr120r2500pro.xacro", "kr210l150.urdf", "lbr_iiwa_14_r820.urdf",
             "lbr_iiwa_14_r820.xacro", "puma560_robot.urdf", "puma560_robot.urdf.xacro",
             "al5d_robot.urdf", "panda_arm.urdf.xacro", "xarm6.xacro"}
    named |= {f"{a}.urdf.xacro" for a in ("px100", "px150", "rx150", "rx200", "vx250", "vx300",
                                          "vx300s", "wx200", "wx250", "wx250s")}
    assert named <= imported, named - imported
    for f, e in zoo.items():
        if "refused" in e:
            assert "\n" not in e["refused"] and any(r in e["refused"] for r in FILE_REFUSALS), \
                (f.name, e["refused"])


def test_zoo_xacro_without_its_package_says_how_to_point_at_it(capsys, tmp_path):
    f = RTB / "xacro" / "kuka_description" / "kuka_kr16" / "urdf" / "kr16_2.xacro"
    code = main(["urdf", "import", str(f), "--tip", "tool0", "--out", str(tmp_path / "m.toml")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "'kuka_kr16_support' not found" in err[0] and "--package-path" in err[0]
    assert "ROS_PACKAGE_PATH" in err[0]


# -- the ROS-style arm ------------------------------------------------------------------
def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err.strip().splitlines()


def test_ros_style_urdf_imports_exactly_and_its_blocks_are_not_joints(capsys, tmp_path):
    code, out, err = _cli(capsys, "urdf", "import", ROS_ARM, "--tip", "tool0",
                          "--out", tmp_path / "arm.toml")
    assert code == 0, err
    assert f"6 revolute joints ({', '.join(ARM_JOINTS)})" in out
    err_mm, err_rot = _fk_error(ROS_ARM, _yourdfpy(ROS_ARM.read_bytes()), "tool0", ARM_JOINTS,
                                np.random.default_rng(1), n=30)
    assert err_mm < TOL_MM and err_rot < 1e-9


def _variant(tmp_path, old, new, count=1, name="arm.urdf"):
    text = ROS_ARM.read_text()
    assert text.count(old) >= count, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, count))
    return path


def _line_of(path, needle) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if needle in line)


def test_extensions_inside_links_and_joints_are_ignored_too(capsys, tmp_path):
    ext = ('<gazebo><joint name="x" type="ball"><origin xyz="nan"/></joint></gazebo>'
           '<mujoco><joint name="y"/></mujoco>')
    path = _variant(tmp_path, '<link name="forearm_link">', '<link name="forearm_link">' + ext)
    path.write_text(path.read_text().replace('<dynamics damping="0.0" friction="0.0"/>',
                                             '<dynamics damping="0.0"/><physics xyz="a b"/>'))
    code, _, err = _cli(capsys, "urdf", "import", path, *FAST, "--tip", "tool0", "--out",
                        tmp_path / "m.toml")
    assert code == 0, err


def test_an_error_names_the_line_of_the_users_file(capsys, tmp_path):
    path = _variant(tmp_path, '<origin xyz="0 0.093 0" rpy="0 0 0"/>',
                    '<origin xyz="0 0.093 zero" rpy="0 0 0"/>')
    # a URDF that xacro wrote keeps the source's comments, ${...} and all: still plain URDF
    path.write_text(path.read_text().replace(
        "<mujoco>", '<!-- <limit lower="${-15 * deg}" upper="$(arg up)"/> -->\n  <mujoco>'))
    code, _, err = _cli(capsys, "urdf", "import", path, "--tip", "tool0", "--out",
                        tmp_path / "m.toml")
    assert code == 2 and len(err) == 1, err
    assert f"line {_line_of(path, 'zero')}: joint 'wrist_2_joint'" in err[0]


def test_a_mimic_on_a_fixed_joint_moves_nothing_and_imports(capsys, tmp_path):
    path = _variant(tmp_path, '<origin xyz="0 0.0823 0" rpy="0 0 1.570796327"/>',
                    '<origin xyz="0 0.0823 0" rpy="0 0 1.570796327"/>'
                    '<mimic joint="wrist_3_joint" multiplier="1"/>')
    err_mm, _ = _fk_error(path, _yourdfpy(path.read_bytes()), "tool0", ARM_JOINTS,
                          np.random.default_rng(5))
    assert err_mm < TOL_MM


WORLD = ('<link name="world"/><joint name="base_joint" type="{}"><parent link="world"/>'
         '<child link="base_link"/></joint><link name="base_link">')

#: variant -> (old, new, tip, what the one line must say)
REFUSED = {
    "prismatic": ('name="elbow_joint" type="revolute">\n    <parent link="upper_arm_link"/>\n'
                  '    <child link="forearm_link"/>\n    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>'
                  '\n    <axis xyz="0 1 0"/>\n    <limit lower="-6.283185307" upper="6.283185307"',
                  'name="elbow_joint" type="prismatic">\n    <parent link="upper_arm_link"/>\n'
                  '    <child link="forearm_link"/>\n    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>'
                  '\n    <axis xyz="0 1 0"/>\n    <limit', "tool0",
                  ["prismatic joint 'elbow_joint' has no <limit lower=... upper=...>"]),
    "floating": ('<link name="base_link">', WORLD.format("floating"), "tool0",
                 ["joint 'base_joint' is floating"]),
    "planar": ('<link name="base_link">', WORLD.format("planar"), "tool0",
               ["joint 'base_joint' is planar"]),
    "mimic": ('<dynamics damping="0.0" friction="0.0"/>\n  </joint>\n  <transmission name='
              '"wrist_3_joint_trans">', '<mimic joint="wrist_2_joint"/>\n  </joint>\n  '
              '<transmission name="wrist_3_joint_trans">', "tool0",
              ["joint 'wrist_3_joint' mimics 'wrist_2_joint'"]),
    "mimic finger": ("", "", "finger_right", ["joint 'finger_right_joint' mimics"]),
    "two parents": ('<joint name="flange_joint" type="fixed">',
                    '<joint name="extra" type="fixed"><parent link="base_link"/><child '
                    'link="forearm_link"/></joint>\n<joint name="flange_joint" type="fixed">',
                    "tool0", ["link 'forearm_link' has two parents", "'elbow_joint'", "'extra'"]),
    "two roots": ('<link name="tool0"/>', '<link name="tool0"/><link name="table"/>', "tool0",
                  ["2 root links ('base_link', 'table')"]),
    "unknown type": ('name="wrist_1_joint" type="revolute"', 'name="wrist_1_joint" type="hinge"',
                     "tool0", ["joint 'wrist_1_joint': unknown type 'hinge'"]),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_a_chain_that_cannot_be_modelled_is_refused_in_one_line(capsys, tmp_path, case):
    old, new, tip, says = REFUSED[case]
    path = _variant(tmp_path, old, new) if old else ROS_ARM
    code, _, err = _cli(capsys, "urdf", "import", path, "--tip", tip, "--out",
                        tmp_path / "m.toml")
    assert code == 2 and len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith("symcal: error: ")
    for s in says:
        assert s in err[0], (s, err[0])
    if case in ("prismatic", "floating", "planar", "mimic", "unknown type"):
        needle = '<joint name="%s"' % re.search(r"joint '(\w+)'", says[0]).group(1)
        assert f"line {_line_of(path, needle)}" in err[0]
    assert not (tmp_path / "m.toml").exists()


#: variant -> (old, new, tip, the chain's moving joints, which is prismatic): prismatic
#: joints on the chain
RAIL = ('<link name="world"/><link name="carriage"/><joint name="rail_joint" type="prismatic">'
        '<parent link="world"/><child link="carriage"/><origin xyz="0.2 -0.1 0.3" '
        'rpy="0.01 0 0.3"/><axis xyz="1 0 0"/><limit lower="0" upper="2.0" effort="1" '
        'velocity="1"/></joint><joint name="mount" type="fixed"><parent link="carriage"/>'
        '<child link="base_link"/><origin xyz="0 0 0.05" rpy="0 0 1.2"/></joint>'
        '<link name="base_link">')
PRISMATIC = {
    "rail": ('<link name="base_link">', RAIL, "tool0", ["rail_joint"] + ARM_JOINTS, 0),
    "elbow": ('name="elbow_joint" type="revolute">\n    <parent link="upper_arm_link"/>\n'
              '    <child link="forearm_link"/>\n    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>'
              '\n    <axis xyz="0 1 0"/>\n    <limit lower="-6.283185307" upper="6.283185307"',
              'name="elbow_joint" type="prismatic">\n    <parent link="upper_arm_link"/>\n'
              '    <child link="forearm_link"/>\n    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>'
              '\n    <axis xyz="0 0.6 0.8"/>\n    <limit lower="-0.1" upper="0.25"', "tool0",
              ARM_JOINTS, 2),
    "finger": ("", "", "finger_left", ARM_JOINTS + ["finger_left_joint"], 6),
}


def _fk_against_yourdfpy(model, path, tip, names, seed=0, n=20):
    """Largest position difference [mm], `model` against yourdfpy on the file `path`, at
    random joint values within the limits (a prismatic joint over its whole travel)."""
    pr = np.array(model.prismatic)
    lo = np.where(pr, model.limits[:, 0], np.maximum(model.limits[:, 0], -180))
    hi = np.where(pr, model.limits[:, 1], np.minimum(model.limits[:, 1], 180))
    q = np.random.default_rng(seed).uniform(lo, hi, (n, len(names)))
    ref = _reference_fk(_yourdfpy(Path(path).read_bytes()), tip, names, q, pr)
    return np.abs(Chain(model).tool_pose(q)[:, :3, 3] - ref[:, :3, 3]).max()


@pytest.mark.parametrize("case", sorted(PRISMATIC))
def test_a_prismatic_joint_imports_exports_and_imports_again(capsys, tmp_path, case):
    from symcal.kinematics.model_toml import load_model, model_to_toml

    old, new, tip, names, slide = PRISMATIC[case]
    path = _variant(tmp_path, old, new) if old else ROS_ARM
    code, out, err = _cli(capsys, "urdf", "import", path, *FAST, "--tip", tip, "--out",
                          tmp_path / "nominal.toml")
    assert code == 0, err
    assert f"{len(names)} joints (1 prismatic, values in mm: {names[slide]})" in out
    nominal = load_model(tmp_path / "nominal.toml")
    assert [p for p in nominal.prismatic] == [k == slide for k in range(len(names))]
    assert _fk_against_yourdfpy(nominal, path, tip, names) < TOL_MM
    if case == "finger":  # the tip is the finger itself: no fixed joint to carry a tool
        return
    j = slide + 1
    cal = nominal.with_deviations({f"d{j}": 0.7, f"a{j}": -0.4, f"alpha{j}": 0.05,
                                   f"theta{j + 1}": 0.03, f"a{j + 2}": 0.3, "alpha4": -0.04})
    model_to_toml(cal, tmp_path / "cal.toml")
    code, out, err = _cli(capsys, "urdf", "export", "--model", tmp_path / "cal.toml", "--urdf",
                          path, "--tip", tip, "--out", tmp_path / "cal.urdf")
    assert code == 0, err
    assert names[slide] in out.splitlines()[0]
    from lxml import etree
    kinds = {e.get("name"): e.get("type")
             for e in etree.parse(str(tmp_path / "cal.urdf")).getroot().findall("joint")}
    assert kinds[names[slide]] == "prismatic"
    # the exported URDF moved by yourdfpy is the calibrated model, the prismatic in metres
    assert _fk_against_yourdfpy(cal, tmp_path / "cal.urdf", tip, names, seed=1) < TOL_MM
    again, _ = model_from_urdf(tmp_path / "cal.urdf", tip)
    assert again.prismatic == cal.prismatic
    q = np.random.default_rng(2).uniform(cal.limits[:, 0], cal.limits[:, 1], (20, len(names)))
    assert np.abs(Chain(again).tool_pose(q)[:, :3, 3] - Chain(cal).tool_pose(q)[:, :3, 3]
                  ).max() < TOL_MM


def test_a_plain_urdf_of_a_model_with_a_rail_is_its_fk(tmp_path):
    from symcal.kinematics.model_toml import load_model
    from symcal.robots.urdf_export import urdf_from_model

    rail = load_model("tx60_rail")
    urdf_from_model(rail, tmp_path / "rail.urdf")
    names = [f"joint{i}" for i in range(1, 8)]
    ref_model = replace_tool(rail)
    assert _fk_against_yourdfpy(ref_model, tmp_path / "rail.urdf", "tool", names) < TOL_MM


def replace_tool(model):
    """`model` as a frame tool: the plain URDF's tip link is the tool frame."""
    from dataclasses import replace

    return replace(model, tool_kind="frame")


def test_a_urdf_in_mm_is_refused_in_one_line(capsys, tmp_path):
    text = re.sub(r'<origin xyz="([^"]+)"',
                  lambda m: '<origin xyz="' + " ".join(f"{1000 * float(v):g}" for v in
                                                       m.group(1).split()) + '"',
                  ROS_ARM.read_text())
    (tmp_path / "mm.urdf").write_text(text)
    code, _, err = _cli(capsys, "urdf", "import", tmp_path / "mm.urdf", "--tip", "tool0",
                        "--out", tmp_path / "m.toml")
    assert code == 2 and len(err) == 1, err
    assert "look like mm" in err[0] and "m long" in err[0]


# -- xacro ------------------------------------------------------------------------------
def _workspace(tmp_path, folder="arm_pkg"):
    """The xacro package copied into a ROS workspace, under a folder name of its own."""
    dest = tmp_path / "ws" / "src" / folder
    shutil.copytree(PACKAGE, dest)
    return dest / "urdf" / "arm.urdf.xacro"


def test_xacro_expands_to_the_same_arm_and_takes_its_arguments(capsys, tmp_path):
    from symcal.robots.urdf import expanded_urdf

    xacro = _workspace(tmp_path)  # $(find ros_arm_description): by its package.xml, above
    q = np.random.default_rng(2).uniform(-170, 170, (20, 6))
    plain, _ = model_from_urdf(ROS_ARM, "tool0", tool="frame")
    for prefix in ("", "left_"):
        src = urdf_source(xacro, [f"prefix:={prefix}"] if prefix else [])
        model, ch = model_from_urdf(src, f"{prefix}tool0", tool="frame")
        assert ch.joints == [prefix + j for j in ARM_JOINTS]
        # the same arm to the plain file's rounding of pi/2 (1.570796327: 2e-10 rad)
        diff = Chain(model).tool_pose(q) - Chain(plain).tool_pose(q)
        assert np.abs(diff[:, :3, 3]).max() < TOL_MM and np.abs(diff[:, :3, :3]).max() < 1e-8
        ref = _reference_fk(_yourdfpy(expanded_urdf(src)), f"{prefix}tool0", ch.joints, q)
        assert np.abs(Chain(model).tool_pose(q)[:, :3, 3] - ref[:, :3, 3]).max() < TOL_MM
    code, out, err = _cli(capsys, "urdf", "import", xacro, "--xacro-arg", "prefix:=r_",
                          "--xacro-arg", "use_gripper:=false", *FAST, "--tip", "r_tool0", "--out",
                          tmp_path / "m.toml")
    assert code == 0 and "r_shoulder_pan_joint" in out, err


def test_xacro_package_found_by_package_path_or_ros_package_path(capsys, tmp_path, monkeypatch):
    xacro = _workspace(tmp_path)
    lonely = tmp_path / "elsewhere" / "arm.urdf.xacro"
    lonely.parent.mkdir()
    shutil.copy(xacro, lonely)
    argv = ["urdf", "import", lonely, *FAST, "--tip", "tool0", "--out", tmp_path / "m.toml"]
    code, _, err = _cli(capsys, *argv)
    assert code == 2 and len(err) == 1, err
    assert "ROS package 'ros_arm_description' not found" in err[0]
    assert "--package-path ros_arm_description=DIR" in err[0]
    for extra in (["--package-path", f"ros_arm_description={xacro.parents[1]}"],
                  ["--package-path", tmp_path / "ws"]):
        code, _, err = _cli(capsys, *argv, *extra)
        assert code == 0, (extra, err)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws" / "src"))
    code, _, err = _cli(capsys, *argv)
    assert code == 0, err
    code, _, err = _cli(capsys, *argv, "--package-path", tmp_path / "nowhere")
    assert code == 2 and "is not a folder" in err[0], err


def test_xacro_argument_errors_are_one_line(capsys, tmp_path):
    xacro = _workspace(tmp_path)
    for arg, says in (("colour:=red", "has no <xacro:arg name=\"colour\"> nor $(arg colour)"),
                      ("prefix", "expected NAME:=VALUE"),
                      ("sim_gazebo:=true", "ROS package 'ros_arm_gazebo' not found")):
        code, _, err = _cli(capsys, "urdf", "import", xacro, "--xacro-arg", arg, "--tip", "tool0",
                            "--out", tmp_path / "m.toml")
        assert code == 2 and len(err) == 1 and says in err[0], (arg, err)


# -- export -----------------------------------------------------------------------------
def _calibrated(capsys, tmp_path, urdf, *extra, tip="tool0"):
    """An imported model with deviations, as a calibrated model file."""
    from symcal.kinematics.model_toml import load_model, model_to_toml

    code, _, err = _cli(capsys, "urdf", "import", urdf, *extra, *FAST, "--tip", tip, "--out",
                        tmp_path / "nominal.toml")
    assert code == 0, err
    cal = load_model(tmp_path / "nominal.toml").with_deviations(
        {"a2": 0.3, "alpha3": 0.05, "theta4": -0.04, "d5": 0.2, "a7": 1.5})
    model_to_toml(cal, tmp_path / "cal.toml")
    return cal


def _exported_error(out, cal, tip):
    from lxml import etree

    urdf = _yourdfpy(out.read_bytes())
    names = [j.get("name") for j in etree.parse(str(out)).getroot().findall("joint")
             if j.get("type") == "revolute"]
    q = np.random.default_rng(3).uniform(-170, 170, (20, 6))
    ref = _reference_fk(urdf, tip, names, q)
    return np.abs(Chain(cal).tool_pose(q)[:, :3, 3] - ref[:, :3, 3]).max()


def test_export_moves_only_the_real_joints_and_keeps_every_block(capsys, tmp_path):
    from lxml import etree

    cal = _calibrated(capsys, tmp_path, ROS_ARM)
    code, _, err = _cli(capsys, "urdf", "export", "--model", tmp_path / "cal.toml", "--urdf",
                        ROS_ARM, "--tip", "tool0", "--out", tmp_path / "cal.urdf")
    assert code == 0, err
    assert _exported_error(tmp_path / "cal.urdf", cal, "tool0") < TOL_MM
    before, after = (etree.parse(str(p)).getroot() for p in (ROS_ARM, tmp_path / "cal.urdf"))
    for tag in ("transmission", "ros2_control", "gazebo", "mujoco"):
        old, new = before.findall(tag), after.findall(tag)
        assert [etree.tostring(e) for e in old] == [etree.tostring(e) for e in new], tag


def test_export_of_a_xacro_writes_plain_urdf(capsys, tmp_path):
    xacro = _workspace(tmp_path)
    cal = _calibrated(capsys, tmp_path, xacro, "--xacro-arg", "prefix:=left_", tip="left_tool0")
    code, _, err = _cli(capsys, "urdf", "export", "--model", tmp_path / "cal.toml", "--urdf",
                        xacro, "--xacro-arg", "prefix:=left_", "--tip", "left_tool0", "--out",
                        tmp_path / "cal.urdf")
    assert code == 0, err
    text = (tmp_path / "cal.urdf").read_text()
    assert "<xacro:" not in text and "${" not in text and "$(" not in text
    assert _exported_error(tmp_path / "cal.urdf", cal, "left_tool0") < TOL_MM
    code, out, err = _cli(capsys, "urdf", "import", tmp_path / "cal.urdf", *FAST, "--tip",
                          "left_tool0", "--out", tmp_path / "again.toml")
    assert code == 0, err


def test_evaluate_and_expand_take_a_xacro(capsys, tmp_path):
    xacro = _workspace(tmp_path)
    rows = ["kind,group,q1,q2,q3,q4,q5,q6,x,y,z,length"]
    for i, q in enumerate(np.random.default_rng(4).uniform(-90, 90, (8, 6))):
        rows.append(f"contact,S{i % 2},{','.join(f'{v:.3f}' for v in q)},0,0,0,")
    (tmp_path / "c.csv").write_text("\n".join(rows) + "\n")
    code, out, err = _cli(capsys, "evaluate", "--urdf", xacro, "--xacro-arg", "prefix:=a_",
                          "--tip", "a_tool0", "--data", tmp_path / "c.csv")
    assert code == 0 and "consistency" in out, err
    code, out, err = _cli(capsys, "urdf", "expand", xacro, "--xacro-arg", "prefix:=a_", "--out",
                          tmp_path / "arm.urdf")
    assert code == 0, err
    assert _yourdfpy((tmp_path / "arm.urdf").read_bytes()).base_link == "a_base_link"


def test_the_survey_study_runs_on_the_ros_style_arm(tmp_path, monkeypatch, capsys):
    import importlib
    import json

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "studies"))
    importlib.import_module("urdf_zoo").main([str(ROS_ARM), "--out", str(tmp_path)])
    t = json.loads((tmp_path / "urdf_zoo.json").read_text())["totals"]
    assert (t["chains"], t["imported"], t["refused"]) == (3, 2, 1), t
    assert t["refused_because"] == {"mimic": 1} and t["worst_fk_mm"] < TOL_MM
    assert t["imported_prismatic"] == 1
    assert "| ros_arm |" in capsys.readouterr().out


def _documented_rtb_commands():
    """``(command, exit status, first line it prints)`` of every rtb-data command of the
    how-to page, as written there (continuation lines joined)."""
    import shlex

    doc = Path(__file__).resolve().parents[1] / "docs" / "howto" / "import_your_robot.md"
    out = []
    for block in re.findall(r"```console\n(.*?)```", doc.read_text(), re.S):
        lines = block.replace("\\\n", " ").splitlines()
        for k, line in enumerate(lines):
            if line.startswith("$ symcal") and "$RTB" in line:
                cmd, _, comment = line[2:].partition("  #")
                code = re.search(r"exit (\d+)", comment)
                shown = lines[k + 1] if k + 1 < len(lines) else ""
                out.append((shlex.split(cmd.replace("$RTB", str(RTB)))[1:],
                            int(code.group(1)) if code else 0, shown))
    return out


def test_the_how_to_pages_rtb_data_commands_run_as_written(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    commands = _documented_rtb_commands()
    assert len(commands) >= 3
    for argv, status, shown in commands:
        code, out, err = _cli(capsys, *argv)
        assert code == status, (argv, err)
        printed = (out.splitlines() + err)[0]
        assert shown.split("...")[-1] in printed, (shown, printed)


@pytest.mark.parametrize("body, xacro", [
    ('<link name="a"/>', False),
    ('<!-- <limit lower="${-pi}"/> --><link name="a"/>', False),  # a comment xacro left
    ('<gazebo><plugin filename="$(find p)/x.so"/></gazebo><link name="a"/>', False),
    ('<link name="${prefix}a"/>', True),
    ('<xacro:property name="x" value="1"/><link name="a"/>', True),
    ('<link name="a"><visual><geometry><mesh filename="$(find p)/m.stl"/></geometry></visual>'
     '</link>', True),
])
def test_a_urdf_is_expanded_only_when_it_is_a_xacro(body, xacro):
    from symcal.robots._xacro import is_xacro

    text = f'<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">{body}</robot>'
    assert is_xacro("r.urdf", text.encode()) is xacro
    assert is_xacro("r.urdf.xacro", text.encode())
