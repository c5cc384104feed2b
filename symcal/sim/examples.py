"""Example inputs for every command of the walk-through: ``symcal example --out DIR``.

A new user has no chessboard views, sphere images or targets yet. This
writes a consistent set, rendered with symcal's own test renderers from a
simulated TX60 cell (the paper's robot, Table 2 deviations, a 25.4 mm sphere):

- ``board/view00.png ...``: chessboard views (9 x 6 inner corners, 25 mm
  squares) of the example camera, for ``symcal camera calibrate``;
- ``example_camera_true.yaml``: that camera's true intrinsics, to compare;
- ``images/*.png`` and ``poses.csv``: the sphere seen from a small TX60
  campaign (4 spheres x 8 poses, 3 gauge pairs) with the cell's realistic
  scatter (:data:`EXAMPLE_SIGMA`), and the joint angles of each image, for
  ``symcal measure --poses``;
- ``targets.csv``: tool targets (x, y, z, roll-pitch-yaw) for ``symcal
  compensate``;
- ``spheres.csv``: sphere centres in the base frame for ``symcal plan``;
- ``my_robot.toml``: the built-in TX60 model, the starting point of a model
  of your own robot (docs/real_robot.md).

Nothing here is measured: it lets every command run before the cell exists.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..models import MODELS_DIR

__all__ = ["EXAMPLE_CAMERA", "EXAMPLE_SIGMA", "example_campaign", "write_examples"]

#: The cell's own scatter [mm] (lateral, along the optical axis) in the sphere images: the
#: arm's repeatability and the camera mount, as in the paper's setting (symcal simulate's
#: defaults). Without it the images are noise-free up to the pixels, the fit's residuals
#: are 100 times below the solve's default sigma, and the solve warns about wrong units.
EXAMPLE_SIGMA = (0.02, 0.05)

#: The example camera: 1280 x 960, f = 1600 px, mild barrel distortion.
EXAMPLE_CAMERA = {"K": [[1600.0, 0, 641.3], [0, 1602.0, 478.6], [0, 0, 1]],
                  "dist": [-0.08, 0.05, 0.0006, -0.0004, 0.0], "width": 1280, "height": 960}


def _camera():
    from ..vision.camera import Camera

    c = EXAMPLE_CAMERA
    return Camera(np.array(c["K"]), np.array(c["dist"]), c["width"], c["height"])


def _board_views(folder: Path, camera, rng, n: int = 14) -> list:
    import cv2

    from ..vision.boards import board_from_spec, render_board

    board = board_from_spec("chessboard:9x6:25")
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n):  # tilts of 15-40 deg in varied directions, most of the frame filled
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        rv = axis / np.linalg.norm(axis) * np.radians(rng.uniform(15, 40))
        R, _ = cv2.Rodrigues(rv)
        centre = np.array([4 * 25.0, 2.5 * 25.0, 0.0])
        tv = np.array([rng.uniform(-30, 30), rng.uniform(-20, 20), rng.uniform(520, 620)]) \
            - R @ centre
        img = render_board(camera, board, rv, tv, supersample=2, noise=1.0, rng=rng)
        p = folder / f"view{k:02d}.png"
        cv2.imwrite(str(p), img)
        paths.append(p)
    return paths


def example_campaign():
    """The campaign the example sphere images show: a TX60 with Table 2's deviations, 4
    spheres x 8 poses and 3 gauge pairs, the sphere centres in the camera frame with the
    cell's scatter :data:`EXAMPLE_SIGMA` [mm]."""
    from ..kinematics.model_toml import load_model
    from .simulate import SimulationSettings, simulate_campaign

    return simulate_campaign(load_model("tx60"), None, SimulationSettings(
        poses_per_sphere=8, n_pairs=3, sigma=EXAMPLE_SIGMA[0], sigma_z=EXAMPLE_SIGMA[1],
        seed=1))[0]


def _sphere_images(folder: Path, poses_csv: Path, camera, rng) -> int:
    import cv2

    from ..kinematics.model_toml import load_model
    from ..vision.render import render_sphere

    model = load_model("tx60")
    c = example_campaign()
    folder.mkdir(parents=True, exist_ok=True)
    n = model.n_joints
    lines = ["image,kind,group," + ",".join(f"q{i}" for i in range(1, n + 1)) + ",length"]
    for i in range(c.n_rows):
        name = f"{c.kind[i]}_{c.group[i]}_{i:03d}.png"
        img = render_sphere(camera, c.xyz[i], 25.4, noise_sigma=2.0, blur_sigma=0.6, rng=rng)
        cv2.imwrite(str(folder / name), img)
        length = "" if not np.isfinite(c.length[i]) else f"{c.length[i]:.4f}"
        lines.append(f"{name},{c.kind[i]},{c.group[i]}," + ",".join(f"{v:.6f}" for v in c.q[i])
                     + f",{length}")
    poses_csv.write_text("\n".join(lines) + "\n")
    return c.n_rows


def write_examples(folder, seed: int = 0) -> list:
    """Write the example inputs into `folder` (see the module); returns the paths written."""
    from ..vision.camera import camera_to_file

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    camera = _camera()
    written = _board_views(folder / "board", camera, rng)
    camera_to_file(camera, folder / "example_camera_true.yaml")
    _sphere_images(folder / "images", folder / "poses.csv", camera, rng)
    (folder / "targets.csv").write_text(
        "# tool targets of the TX60 camera frame in the base frame [mm, deg]\n"
        "x,y,z,rx,ry,rz\n400,0,-100,180,0,0\n420,-50,-80,180,10,30\n380,60,-120,170,0,-20\n"
        "450,20,-60,180,-15,0\n")
    (folder / "spheres.csv").write_text(
        "name,x,y,z\nS1,420,-120,-150\nS2,420,120,-150\nS3,500,-60,-100\nS4,500,80,-120\n")
    model_file = MODELS_DIR / "tx60.toml"
    (folder / "my_robot.toml").write_text(
        "# Start from this copy of symcal's TX60 model: change the joint table, the limits\n"
        "# and the tool for your robot (docs/real_robot.md).\n" + model_file.read_text())
    written += [folder / n for n in ("example_camera_true.yaml", "poses.csv", "targets.csv",
                                     "spheres.csv", "my_robot.toml")]
    written += sorted((folder / "images").glob("*.png"))
    return written
