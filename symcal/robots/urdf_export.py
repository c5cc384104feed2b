"""A calibrated model back into its URDF, and a plain URDF of any MDH model."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..kinematics.model import RobotModel
from ._urdfsource import load_urdf_document
from ._urdfxml import M_TO_MM, MOVING, _load, _mdh, _origin, chain_from_urdf

__all__ = ["export_urdf", "urdf_from_model", "joint_errors_path", "write_joint_errors"]


def joint_errors_path(urdf_out) -> Path:
    """Where the joint-error terms of an exported URDF go: ``<out>.joint_errors.yaml``."""
    out = Path(urdf_out)
    return out.with_name(out.stem + ".joint_errors.yaml")


def write_joint_errors(model: RobotModel, path, info: dict) -> None:
    """The joint-error terms a URDF cannot hold, as YAML, with the formula to apply them.

    `info` is what :func:`export_urdf` returned: the URDF names of joints
    1..n, their child links and the compliance proxy's points. Values in
    radians (what a URDF consumer's joint angles are in) and, beside them, in
    the model file's degrees.
    """
    joint_names = info["joints"]
    from .._io import atomic_write
    from ..kinematics.model import parse_term

    lines = [f"# joint-error terms of {model.name}, written by symcal beside its URDF,",
             "# which holds the geometric part only. Before the URDF's forward kinematics,",
             "# replace every joint angle q_j [rad] by",
             "#   q_j + sum over the terms of joint j of",
             "#     sin: value_rad * sin(order * q_j)",
             "#     cos: value_rad * cos(order * q_j)",
             "#     compliance: value_rad_per_Nm * tau_j(q)",
             "# tau_j(q) [N m]: the gravity torque about joint j's axis of the point masses",
             "# of `masses` beyond joint j (xyz in the frame of their link of this URDF),",
             "# gravity 9.81 m/s^2 along -z of the base link, all at the commanded angles q",
             "# (symcal.kinematics.chain.gravity_torques_sx; masses_from: the URDF's",
             "# <inertial> elements, or the proxy of 1 kg at the middle of every link).",
             "format: symcal-joint-errors-1",
             f"model: {json_str(model.name)}",
             "terms:"]
    for name, value in model.terms.items():
        j, kind, k = parse_term(name)
        kind = {"s": "sin", "c": "cos", "g": "compliance"}[kind]
        unit = "rad_per_Nm" if kind == "compliance" else "rad"
        lines += [f"  {name}:", f"    joint: {json_str(joint_names[j - 1])}",
                  f"    joint_index: {j}", f"    kind: {kind}"]
        if kind != "compliance":
            lines.append(f"    order: {k}")
        lines += [f"    value_{unit}: {float(np.radians(value))!r}",
                  f"    value_{'deg_per_Nm' if kind == 'compliance' else 'deg'}: {value!r}"]
    if any(parse_term(n)[1] == "g" for n in model.terms):
        lines += [f"masses_from: {'inertials' if model.masses else 'proxy'}", "masses:"]
        for m in info["masses"]:
            lines += [f"  - link: {json_str(m['link'])}", f"    mass_kg: {m['mass_kg']!r}",
                      f"    xyz_m: [{', '.join(repr(v) for v in m['xyz_m'])}]"]
    with atomic_write(path) as fh:
        fh.write("\n".join(lines) + "\n")


def json_str(text: str) -> str:
    """A YAML scalar that is safe whatever the text: a JSON string is valid YAML."""
    import json

    return json.dumps(str(text))


def _mdh_frames(model: RobotModel) -> list:
    """World frames at q = 0 of the MDH chain: F_0 (base), F_1 .. F_n, and the tool."""
    from ..kinematics.chain import params_to_internal

    p = params_to_internal(model.nominal.reshape(-1), model.n_joints + 1).reshape(-1, 5)
    F = [np.array(model.base, float)]
    for row in p:
        F.append(F[-1] @ _mdh(*row))
    return F


def _origin_attributes(T) -> dict:
    from ..kinematics.frames import rpy_from_rotation

    xyz = " ".join(repr(float(v) / M_TO_MM) for v in T[:3, 3])
    rpy = " ".join(repr(float(v)) for v in rpy_from_rotation(T[:3, :3]))
    return {"xyz": xyz, "rpy": rpy}


def _set_origin(joint_el, T):
    from lxml import etree

    origin = joint_el.find("origin")
    if origin is None:
        origin = etree.SubElement(joint_el, "origin")
    for k, v in _origin_attributes(T).items():
        origin.set(k, v)


def _chain_joints(urdf, ch) -> list:
    """The chain's joints from base to tip, with the fixed joints before each moving one."""
    parent_joint = {j.child: j for j in urdf.robot.joints}
    order, link = [], ch.tip
    while link != ch.base:
        j = parent_joint[link]
        order.append(j)
        link = j.parent
    return order[::-1]


def _check_joints(ch, nominal, calibrated, urdf_path) -> None:
    """The models' joints must be the chain's: as many, and prismatic where it is."""
    if calibrated.n_joints != len(ch.joints) or nominal.n_joints != len(ch.joints):
        raise InputError(f"{urdf_path}: the chain {ch.base} -> {ch.tip} has {len(ch.joints)} "
                         f"moving joints, the model {calibrated.n_joints}")
    if tuple(ch.prismatic) != calibrated.prismatic:
        raise InputError(f"{urdf_path}: the chain {ch.base} -> {ch.tip} has prismatic joints "
                         f"{[j for j, p in zip(ch.joints, ch.prismatic) if p]}, the model at "
                         f"{[j + 1 for j, p in enumerate(calibrated.prismatic) if p]}")


def export_urdf(nominal: RobotModel, calibrated: RobotModel, urdf_path, out_path,
                tip: str, base: str | None = None, tool: str = "point") -> dict:
    """Write `calibrated`'s kinematics into a copy of the URDF at `urdf_path`.

    `urdf_path` may be a xacro (a path or a :class:`~._urdfsource.UrdfSource`):
    the copy is then its expansion, a plain URDF.

    Every moving joint of the chain (revolute, continuous or prismatic; its
    axis and type kept) gets the origin that makes the URDF's
    forward kinematics equal the calibrated model's; the link frames move
    with the calibrated joints (each keeps the pose it had relative to its
    MDH frame in the nominal model), so visual, collision and inertial
    origins, which are given in their link frames, stay attached to their
    links. Fixed joints keep their origins, except the last one before the
    tip, which takes the calibrated tool offset (its translation for a point
    tool, its whole transform for a frame tool). Every other element is kept.

    `nominal` is the model imported from the URDF, `calibrated` its calibration,
    `out_path` the copy to write; `tip`, `base` and `tool` as given to
    :func:`model_from_urdf`.

    Returns
    -------
    dict
        ``{"joints": [...], "tip_joint": name}``: the joints whose origin changed.
    """
    from lxml import etree

    ch = chain_from_urdf(urdf_path, tip, base)
    _check_joints(ch, nominal, calibrated, urdf_path)
    order = _chain_joints(_load(urdf_path), ch)
    F_nom, F_cal = _mdh_frames(nominal), _mdh_frames(calibrated)
    # Nominal world poses at q = 0 of every link on the chain.
    world = {ch.base: np.eye(4)}
    for j in order:
        world[j.child] = world[j.parent] @ _origin(j, urdf_path)
    # The link of moving joint i keeps its pose relative to MDH frame i-1 (joint i turns
    # about, or slides along, that frame's z).
    new_world = {ch.base: np.eye(4)}
    changed = []
    # The whole file (a xacro's expansion); only <robot>'s own <joint> children are joints
    tree = etree.fromstring(load_urdf_document(urdf_path).text)
    by_name = {el.get("name"): el for el in tree.findall("joint")}
    k = 0
    for j in order:
        O_old = _origin(j, urdf_path)
        if j.type in MOVING:
            C = np.linalg.inv(F_nom[k]) @ world[j.child]
            new_world[j.child] = F_cal[k] @ C
            O_new = np.linalg.inv(new_world[j.parent]) @ new_world[j.child]
            _set_origin(by_name[j.name], O_new)
            changed.append(j.name)
            k += 1
        else:
            new_world[j.child] = new_world[j.parent] @ O_old
    # The tip: the last fixed joint takes the calibrated tool.
    tip_joint = order[-1]
    if tip_joint.type in MOVING:
        raise InputError(f"{urdf_path}: the tip {tip!r} is the child of a {tip_joint.type} "
                         "joint; add a fixed tip link to carry the tool")
    T_tool_cal = F_cal[-1]
    parent_world = new_world[tip_joint.parent]
    O_tip = np.linalg.inv(parent_world) @ T_tool_cal
    if tool == "point":
        O_keep = _origin(tip_joint, urdf_path)
        O_keep[:3, 3] = O_tip[:3, 3]
        O_tip = O_keep
    _set_origin(by_name[tip_joint.name], O_tip)
    from .._io import atomic_write

    text = etree.tostring(tree, xml_declaration=True, encoding="utf-8", pretty_print=True)
    with atomic_write(out_path, "wb") as fh:
        fh.write(text)
    links = [j.child for j in order if j.type in MOVING]
    return {"joints": changed, "tip_joint": tip_joint.name, "links": links,
            "masses": _mass_points(F_cal, links, new_world, calibrated.masses)}


def _mass_points(F, links, link_world, masses=()) -> list:
    """The gravity torques' point masses in the exported URDF's link frames [m, kg].

    `masses` (:attr:`RobotModel.masses`, in the MDH frames) where the model has
    them; else the proxy's: 1 kg at the middle of every segment between
    consecutive MDH frame origins (the last one ends at the tool). Segment
    ``i`` joins the origin of MDH frame ``i`` (on joint ``i + 1``'s axis) to
    that of frame ``i + 1``: both are rigid in the child link of joint
    ``i + 1``; the last one (flange to tool) is rigid in the last link.
    """
    n = len(links)
    if masses:
        world = [(k, kg, F[k] @ np.array([x, y, z, 1.0])) for k, kg, x, y, z in masses]
    else:
        ends = [f[:3, 3] for f in F]  # F_0 .. F_n and the tool
        world = [(min(i + 1, n), 1.0, np.append(0.5 * (ends[i] + ends[i + 1]), 1.0))
                 for i in range(n + 1)]
    out = []
    for k, kg, point in world:
        link = links[k - 1]
        local = np.linalg.inv(link_world[link]) @ point
        out.append({"link": link, "mass_kg": float(kg),
                    "xyz_m": [float(v) / M_TO_MM for v in local[:3]]})
    return out


def urdf_from_model(model: RobotModel, out_path, robot_name: str = "symcal_robot") -> None:
    """A plain URDF of an MDH model (links without geometry), tip link ``tool``.

    Joint i's frame is MDH frame i-1 rotated by ``q_i`` about its z axis (moved
    by ``q_i`` along it for a prismatic joint: type ``prismatic``, limits in
    metres); the tool is a fixed joint.
    """
    from lxml import etree

    from ..kinematics.chain import params_to_internal
    from .._io import atomic_write

    p = params_to_internal(model.nominal.reshape(-1), model.n_joints + 1).reshape(-1, 5)
    root = etree.Element("robot", name=robot_name)
    names = ["base"] + [f"link{i}" for i in range(1, model.n_joints + 1)] + ["tool"]
    for n in names:
        etree.SubElement(root, "link", name=n)
    for i in range(model.n_joints + 1):
        origin = model.base if i == 0 else _mdh(*p[i - 1])
        last = i == model.n_joints
        kind = "fixed" if last else "prismatic" if model.is_prismatic(i + 1) else "revolute"
        j = etree.SubElement(root, "joint", name="tool_joint" if last else f"joint{i + 1}",
                             type=kind)
        etree.SubElement(j, "origin", **_origin_attributes(origin @ (_mdh(*p[i]) if last else np.eye(4))))
        etree.SubElement(j, "parent", link=names[i])
        etree.SubElement(j, "child", link=names[i + 1])
        if not last:
            etree.SubElement(j, "axis", xyz="0 0 1")
            lo, hi = (np.asarray(model.limits[i]) / M_TO_MM if kind == "prismatic"
                      else np.radians(model.limits[i]))
            etree.SubElement(j, "limit", lower=repr(float(lo)), upper=repr(float(hi)),
                             effort="100", velocity="1")
    text = etree.tostring(root, xml_declaration=True, encoding="utf-8", pretty_print=True)
    with atomic_write(out_path, "wb") as fh:
        fh.write(text)
