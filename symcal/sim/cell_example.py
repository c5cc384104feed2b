"""Example inputs of the camera cell from nothing: ``symcal example-cell --out DIR``.

A simulated TX60 cell (the paper's Table 2 arm errors) whose camera sits
5 mm and 3 deg off the model's nominal tool, with four spheres nobody
measured. A small camera (640 x 480 px) keeps the rendering quick. Written:

- ``board/cal*.png``: hand-held chessboard views (9 x 6 inner corners, 25 mm
  squares), for ``symcal camera calibrate``;
- ``handeye/he*.png`` and ``handeye_joints.csv``: the board, fixed on the
  table, seen from the robot, and the joints of each view, for ``symcal camera
  handeye``;
- ``locate/*.png`` and ``locate_joints.csv``: a few views of each sphere
  (``group``), taken by pointing the camera with the nominal tool at where the
  user believes it stands, for ``symcal locate``;
- ``cell_truth.json``: the true mount and sphere centres, to compare.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["write_cell_example", "record_planned_images", "CELL_SPHERES"]

#: The example's true sphere centres [mm].
CELL_SPHERES = {"S1": [420.0, -120.0, -150.0], "S2": [420.0, 120.0, -150.0],
                "S3": [500.0, -60.0, -100.0], "S4": [500.0, 80.0, -120.0]}


def _joints_csv(path, names, q, groups=None):
    head = ["image"] + (["group"] if groups else []) + [f"q{i + 1}" for i in range(q.shape[1])]
    lines = [",".join(head)]
    for k, (n, qq) in enumerate(zip(names, q)):
        lines.append(",".join([n] + ([groups[k]] if groups else []) + [f"{v:.6f}" for v in qq]))
    Path(path).write_text("\n".join(lines) + "\n")


def _hand_held(cell, rng, n):
    from ..vision.boards import render_board
    from .cell import hand_held_pose

    out = []
    for _ in range(n):
        rv, tv = hand_held_pose(cell.board, rng)
        out.append(render_board(cell.camera, cell.board, rv, tv, supersample=2, noise=1.0,
                                rng=rng))
    return out


def _example_cell(seed: int):
    """``(nominal model, the true cell, the arm's deviations)`` of the example (`seed`)."""
    from ..kinematics.model_toml import load_model
    from ..vision.boards import board_from_spec
    from ..vision.camera import Camera
    from .cell import simulated_cell
    from .truth import paper_deviations

    model = load_model("tx60")
    camera = Camera.ideal(f=800.0, width=640, height=480, dist=(-0.06, 0.03, 0.0004, -0.0003))
    arm = {k: v for k, v in paper_deviations().items() if not k.endswith("7")}
    cell = simulated_cell(model, camera, board_from_spec("chessboard:9x6:25"), CELL_SPHERES,
                          deviations=arm, seed=seed + 100)
    return model, cell, arm


def record_planned_images(poses_csv, folder, seed: int = 0) -> list:
    """The example cell's robot runs a plan: an image of every row of `poses_csv` (the
    ``*_images.csv`` of ``plan --poses-out``, what ``measure --poses`` reads) saved in
    `folder` under its name. A point row sees its sphere where it truly stands; a
    gauge pair's first sphere stands where the true camera looks (its planned stand-off), the
    second the gauge's length from it towards where the camera looks then."""
    import csv

    import cv2

    from ..errors import InputError
    from ..vision.render import render_sphere
    from .cell import gauge_far_ends

    _, cell, _ = _example_cell(seed)
    with open(poses_csv, newline="") as fh:
        rows = [r for r in csv.DictReader(x for x in fh if not x.startswith("#"))]
    if not rows or not {"q1", "group", "kind", "length", "image"} <= set(rows[0]):
        raise InputError(f"{poses_csv}: not the image poses of symcal plan --poses-out (its "
                         "*_images.csv: image,kind,group,q1..qn,length)")
    rows = [r for r in rows if r.get("role", "measure") == "measure"]
    n = cell.model.n_joints
    q = np.array([[float(r[f"q{i + 1}"]) for i in range(n)] for r in rows])
    T = cell.camera_pose(q)
    far = np.array([float(r.get("standoff_mm") or 300.0) for r in rows])
    P = T[:, :3, 3] + T[:, :3, 2] * far[:, None]  # where the true camera looks
    for k, r in enumerate(rows):
        if r["kind"] == "point":
            P[k] = cell.spheres[r["group"]]
    P = gauge_far_ends(P, [r["kind"] for r in rows], [r["group"] for r in rows],
                       [float(r["length"] or "nan") for r in rows])
    rng = np.random.default_rng(seed + 7)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for k, r in enumerate(rows):
        c = T[k, :3, :3].T @ (P[k] - T[k, :3, 3]) + rng.normal(0, 0.02, 3)  # repeatability
        img = render_sphere(cell.camera, c, cell.diameter, noise_sigma=2.0, blur_sigma=0.6,
                            rng=rng)
        written.append(folder / r["image"])
        cv2.imwrite(str(written[-1]), img)
    return written


def write_cell_example(folder, seed: int = 0, n_calib: int = 10, n_handeye: int = 16,
                       n_locate: int = 4) -> list:
    """Write the example (see the module) into `folder`; returns the paths written."""
    import cv2

    from ..kinematics.chain import Chain
    from .cell import board_images, look_at_poses, sphere_images

    folder = Path(folder)
    rng = np.random.default_rng(seed)
    model, cell, arm = _example_cell(seed)
    written = []
    for sub, images in (("board", _hand_held(cell, rng, n_calib)),):
        (folder / sub).mkdir(parents=True, exist_ok=True)
        for k, img in enumerate(images):
            written.append(folder / sub / f"cal{k:02d}.png")
            cv2.imwrite(str(written[-1]), img)
    c = cell.board_pose[:3, :3] @ np.array([100.0, 62.5, 0]) + cell.board_pose[:3, 3]
    q = look_at_poses(model, c, (520, 580), rng, n_handeye, max_tilt=30, min_tilt=15)
    (folder / "handeye").mkdir(exist_ok=True)
    names = [f"he{k:02d}.png" for k in range(len(q))]
    for n, img in zip(names, board_images(cell, q, rng=rng, supersample=1)):
        cv2.imwrite(str(folder / "handeye" / n), img)
        written.append(folder / "handeye" / n)
    _joints_csv(folder / "handeye_joints.csv", names, q)
    names, groups, qs = [], [], []
    (folder / "locate").mkdir(exist_ok=True)
    for g, P in cell.spheres.items():
        guess = P + rng.normal(0, 5.0, 3)  # where the user believes the sphere is
        qg = look_at_poses(model, guess, 180.0, rng, n_locate, max_tilt=30, min_tilt=15)
        for k, img in enumerate(sphere_images(cell, g, qg, rng=rng)):
            names.append(f"{g}_{k}.png"), groups.append(g), qs.append(qg[k])
            cv2.imwrite(str(folder / "locate" / names[-1]), img)
            written.append(folder / "locate" / names[-1])
    _joints_csv(folder / "locate_joints.csv", names, np.array(qs), groups)
    X = cell.mount
    truth = {"mount_in_flange": {"matrix": X.tolist()},
             "mount_off_nominal": {"translation_mm": float(np.linalg.norm(
                 X[:3, 3] - Chain(model).tool_transform()[:3, 3]))},
             "spheres": {g: list(map(float, P)) for g, P in cell.spheres.items()},
             "arm_deviations": arm}
    (folder / "cell_truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    written += [folder / n for n in ("handeye_joints.csv", "locate_joints.csv",
                                     "cell_truth.json")]
    return written
