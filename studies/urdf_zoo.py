"""Every URDF and xacro of a collection through symcal's import, FK against yourdfpy's own.

For every ``*.urdf`` and ``*.xacro`` file given (default: every one of the
``rtb-data`` package, robot descriptions nobody here wrote), expanded by xacro
when it is one, every serial chain from the root to a leaf with at least 3
revolute joints is imported as ``symcal urdf import`` does (a frame tool, so
that the whole pose is compared), its prismatic joints too (torso lifts,
rails, fingers), and the forward kinematics of the imported MDH model is
compared with yourdfpy's own (its scene graph, ``URDF.update_cfg`` /
``get_transform``, read from the whole file with its extensions) at
``--configs`` random configurations within the joint limits (a prismatic
joint over its whole travel, in mm; yourdfpy's in metres).

A chain with a floating, planar or mimic joint must be refused, in one line
naming that joint. A file that is refused as a whole (a xacro of
macros only, a package it includes that is nowhere) is listed with its reason.

Outcomes per chain: ``imported`` (with its FK error), ``refused`` (as the rules
say), and the two failures, ``refused but revolute`` and ``imported but
should be refused``, and ``FK mismatch`` (above 1e-6 mm).

Writes ``urdf_zoo.json`` and ``urdf_zoo.md`` (``urdf_zoo_TAG.*`` with ``--tag``) into
``--out`` and prints the table. On pinocchio's example-robot-data (69 URDFs; its
wheel from PyPI unzipped, meshes left out)::

    python studies/urdf_zoo.py .../share/example-robot-data/robots --tag example_robot_data

    python studies/urdf_zoo.py [PATH ...] [--package-path [NAME=]DIR ...] [--configs 20]
        [--seed 0] [--out paper_figures] [--tag NAME]
"""

from __future__ import annotations

import argparse
import io
import json
import logging
import os
import time
from pathlib import Path

import numpy as np

from symcal.errors import SymcalError
from symcal.kinematics.chain import Chain
from symcal.robots.urdf import expanded_urdf, model_from_urdf, urdf_source

#: FK agreement required of an imported chain [mm].
TOL_MM = 1e-6
MOVING = ("revolute", "continuous", "prismatic", "floating", "planar")
#: What symcal models: the first three of MOVING.
MODELLED = MOVING[:3]


def rtb_data() -> tuple:
    """rtb-data's description folders, and where its xacros' packages are.

    rtb-data keeps ROS-Industrial's ``kuka_<arm>_support`` packages as the
    folders ``kuka_description/kuka_<arm>`` and ``abb_irb140`` as
    ``abb_irb140_description``, without their package.xml: the xacros that
    ``$(find ...)`` them need ``--package-path NAME=DIR``, as a user's would.
    """
    import rtbdata

    root = Path(rtbdata.__file__).parent
    folders = [root / "xacro", root / "armer_xarm" / "data" / "xacro"]
    kuka = root / "xacro" / "kuka_description"
    packages = [f"{d.name}_support={d}" for d in sorted(kuka.glob("kuka_*"))
                if d.is_dir() and d.name != "kuka_resources"]
    packages.append(f"abb_irb140={root / 'xacro' / 'abb_irb140_description'}")
    return folders, packages


def rtb_version() -> str:
    from importlib.metadata import version

    return version("rtb-data")


def description_files(paths) -> list:
    """Every ``*.urdf`` and ``*.xacro`` file in `paths` (files or folders), sorted."""
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            out += [f for f in p.rglob("*") if f.is_file() and f.name.endswith((".urdf", ".xacro"))]
        else:
            out.append(p)
    return sorted(set(out))


def leaf_chains(robot) -> list:
    """``(leaf, [joint, ...])`` from the root to every leaf link of a yourdfpy robot."""
    parent_joint = {j.child: j for j in robot.joints}
    has_child = {j.parent for j in robot.joints}
    out = []
    for link in robot.links:
        if link.name in has_child:
            continue
        path, name = [], link.name
        while name in parent_joint:
            path.append(parent_joint[name])
            name = parent_joint[name].parent
        out.append((link.name, path[::-1]))
    return out


def yourdfpy_fk(urdf, root, leaf, names, q_deg, prismatic=None) -> np.ndarray:
    """yourdfpy's tip frames [mm] at `q_deg` (rows) of the joints `names` [deg; mm for the
    `prismatic` ones, given to yourdfpy in metres]."""
    out = []
    pr = np.zeros(len(names), bool) if prismatic is None else np.asarray(prismatic, bool)
    for q in np.where(pr, np.asarray(q_deg, float) / 1000.0, np.radians(q_deg)):
        urdf.update_cfg(dict(zip(names, q)))
        T = np.array(urdf.get_transform(leaf, root), dtype=float)
        T[:3, 3] *= 1000.0
        out.append(T)
    return np.array(out)


def survey_chain(src, urdf, leaf, joints, rng, n_configs) -> dict:
    """Import one chain and compare its FK with yourdfpy's; or check that it is refused."""
    revolute = [j for j in joints if j.type in ("revolute", "continuous")]
    moving = [j for j in joints if j.type in MODELLED]
    bad = [j for j in joints if j.type in MOVING[3:] or (j.mimic is not None and j.type != "fixed")]
    row = {"tip": leaf, "revolute": len(revolute),
           "prismatic": sum(j.type == "prismatic" for j in joints),
           "must_refuse": f"{bad[0].name} ({'mimic' if bad[0].mimic is not None else bad[0].type})"
           if bad else None}
    try:
        model, ch = model_from_urdf(src, leaf, tool="frame")
    except SymcalError as exc:
        msg = str(exc)
        row["message"] = msg
        one_line = "\n" not in msg
        row["outcome"] = ("refused" if bad and one_line and bad[0].name in msg
                          else "refused but revolute")
        return row
    if bad:
        row["outcome"] = "imported but should be refused"
        return row
    names, pr = [j.name for j in moving], ch.prismatic
    lo = np.where(pr, ch.limits[:, 0], np.maximum(ch.limits[:, 0], -180.0))
    hi = np.where(pr, ch.limits[:, 1], np.minimum(ch.limits[:, 1], 180.0))
    q = rng.uniform(lo, hi, (n_configs, len(names)))
    T_sym = Chain(model).tool_pose(q)
    T_ref = yourdfpy_fk(urdf, urdf.base_link, leaf, names, q, pr)
    row["fk_mm"] = float(np.max(np.linalg.norm(T_sym[:, :3, 3] - T_ref[:, :3, 3], axis=1)))
    row["fk_rot"] = float(np.max(np.abs(T_sym[:, :3, :3] - T_ref[:, :3, :3])))
    row["joints_match"] = ch.joints == names
    ok = row["fk_mm"] <= TOL_MM and row["fk_rot"] <= 1e-9 and row["joints_match"]
    row["outcome"] = "imported" if ok else "FK mismatch"
    return row


def survey_file(path, package_paths, rng, n_configs=20, min_revolute=3) -> dict:
    """Every chain of one description file (see the module docstring)."""
    import yourdfpy

    src = urdf_source(path, package_paths=package_paths)
    entry = {"file": str(path), "chains": []}
    try:
        text = expanded_urdf(src)
    except SymcalError as exc:
        entry["refused"] = str(exc)
        return entry
    # yourdfpy reads the whole text itself: an independent parse of the same description
    urdf = yourdfpy.URDF.load(io.BytesIO(text), load_meshes=False, build_scene_graph=True,
                              build_collision_scene_graph=False, load_collision_meshes=False)
    entry["robot"] = urdf.robot.name
    for leaf, joints in leaf_chains(urdf.robot):
        if sum(j.type in ("revolute", "continuous") for j in joints) >= min_revolute:
            entry["chains"].append(survey_chain(src, urdf, leaf, joints, rng, n_configs))
    return entry


def totals(entries) -> dict:
    chains = [c for e in entries for c in e["chains"]]
    out = {"files": len(entries), "files_refused": sum("refused" in e for e in entries),
           "chains": len(chains)}
    for c in chains:
        out[c["outcome"]] = out.get(c["outcome"], 0) + 1
    errs = [c["fk_mm"] for c in chains if "fk_mm" in c]
    out["worst_fk_mm"] = max(errs) if errs else None
    out["worst_fk_rot"] = max((c["fk_rot"] for c in chains if "fk_rot" in c), default=None)
    why: dict = {}
    for c in chains:
        if c["outcome"] == "refused":
            kind = c["must_refuse"].split("(")[1].rstrip(")")
            why[kind] = why.get(kind, 0) + 1
    out["refused_because"] = why
    out["imported_prismatic"] = sum(c["outcome"] == "imported" and c["prismatic"] > 0
                                    for c in chains)
    return out


def table(entries, base=None) -> str:
    """A markdown table: one row per file."""
    lines = ["| file | robot | chains | imported | refused (why) | worst FK [mm] |",
             "|---|---|---:|---:|---|---:|"]
    for e in entries:
        name = os.path.relpath(e["file"], base) if base else e["file"]
        if "refused" in e:
            lines.append(f"| {name} | - | - | - | file: {e['refused'].split(': ', 1)[-1][:70]} | - |")
            continue
        cs = e["chains"]
        imp = [c for c in cs if c["outcome"] == "imported"]
        ref = [c for c in cs if c["outcome"] == "refused"]
        why = sorted({c["must_refuse"].split("(")[1].rstrip(")") for c in ref})
        bad = [c for c in cs if c["outcome"] not in ("imported", "refused")]
        worst = max((c["fk_mm"] for c in cs if "fk_mm" in c), default=None)
        lines.append(f"| {name} | {e['robot']} | {len(cs)} | {len(imp)} | {len(ref)}"
                     + (f" ({', '.join(why)})" if why else "")
                     + (f" **{len(bad)} failed**" if bad else "")
                     + f" | {'-' if worst is None else f'{worst:.1e}'} |")
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.strip().split("\n")[0])
    ap.add_argument("paths", nargs="*", help="URDF/xacro files or folders (default: rtb-data)")
    ap.add_argument("--package-path", action="append", default=[], metavar="[NAME=]DIR")
    ap.add_argument("--configs", type=int, default=20, help="random configurations per chain")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="paper_figures")
    ap.add_argument("--tag", default="", help="outputs urdf_zoo_TAG.json/.md (another collection)")
    args = ap.parse_args(argv)
    # yourdfpy logs every mimic of an unactuated joint at each configuration (humanoid hands)
    logging.getLogger("yourdfpy").setLevel(logging.ERROR)
    if args.paths:
        paths, packages = args.paths, args.package_path
    else:
        paths, packages = rtb_data()
        packages += args.package_path
    base = os.path.commonpath([str(Path(p).resolve().parent if Path(p).is_file() else
                                   Path(p).resolve()) for p in paths])
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    entries = [survey_file(f, packages, rng, args.configs) for f in description_files(paths)]
    result = {"totals": totals(entries), "seconds": round(time.perf_counter() - t0, 1),
              "tolerance_mm": TOL_MM, "configs": args.configs, "seed": args.seed,
              "package_paths": packages, "files": entries}
    result["collection"] = Path(base).name if args.paths else f"rtb-data {rtb_version()}"
    stem = "urdf_zoo" + (f"_{args.tag}" if args.tag else "")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, indent=1)
    if base:  # file names relative to the collection, as the table shows them
        text = text.replace(json.dumps(base + os.sep)[1:-1], "")
        text = text.replace(json.dumps(base)[1:-1], "<collection>")
    (Path(args.out) / f"{stem}.json").write_text(text)
    t = result["totals"]
    summary = (f"{t['files']} files ({t['files_refused']} refused whole), {t['chains']} chains "
               f"with >= 3 revolute joints: {t.get('imported', 0)} imported "
               f"({t['imported_prismatic']} through a prismatic joint; worst FK "
               f"{t['worst_fk_mm']:.1e} mm against yourdfpy), {t.get('refused', 0)} refused "
               f"({', '.join(f'{v} {k}' for k, v in t['refused_because'].items())}), "
               f"{t['chains'] - t.get('imported', 0) - t.get('refused', 0)} failed")
    (Path(args.out) / f"{stem}.md").write_text(table(entries, base) + "\n\n" + summary + "\n")
    print(table(entries, base))
    print(summary)
    print(json.dumps(result["totals"]))
    return result


if __name__ == "__main__":
    main()
