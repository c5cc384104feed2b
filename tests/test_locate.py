"""locate: sphere centres in the base frame from a few rendered images each, and the
hand-eye and locate commands on rendered images of a simulated cell."""

import json

import cv2
import numpy as np
import pytest

from symcal.cli.main import main
from symcal.kinematics.chain import Chain
from symcal.kinematics.model_toml import load_model
from symcal.planning.candidates import spheres_from_csv
from symcal.sim.cell import (board_images, board_views, look_at_poses, simulated_cell,
                             sphere_images)
from symcal.sim.examples import _camera
from symcal.vision.boards import board_from_spec
from symcal.vision.camera import Camera, camera_to_file
from symcal.vision.detect import measure_sphere
from symcal.vision.handeye import _difference, hand_eye
from symcal.vision.handeye_io import model_with_mount, mount_tool
from symcal.vision.locate import locate_sphere

SPHERES = {"S1": [420.0, -120.0, -150.0], "S2": [420.0, 120.0, -150.0],
           "S3": [500.0, -60.0, -100.0]}


def _centre(cell):
    return cell.board_pose[:3, :3] @ np.array([100.0, 62.5, 0]) + cell.board_pose[:3, 3]


def test_centres_within_a_tenth_of_a_mm_and_three_std():
    model = load_model("tx60")
    cell = simulated_cell(model, _camera(), board_from_spec("chessboard:9x6:25"), SPHERES,
                          seed=4)
    rng = np.random.default_rng(0)
    views = board_views(cell, look_at_poses(model, _centre(cell), (450, 600), rng, 20), 0.2,
                        rng)
    he = hand_eye(views, cell.camera, model)
    values, _, along = mount_tool(he, model)
    user = model_with_mount(model, values)  # the user points the camera with the mount found
    for name, P in cell.spheres.items():
        guess = P + rng.normal(0, 5, 3)  # where the user believes the sphere is
        q = look_at_poses(user, guess, 200 + along, rng, 5, max_tilt=30)
        ms = [measure_sphere(im, cell.camera, cell.diameter)
              for im in sphere_images(cell, name, q, rng=rng)]
        assert all(m.ok for m in ms)
        loc = locate_sphere(np.array([m.xyz for m in ms]), np.array([m.std_xyz for m in ms]),
                            Chain(model).flange_pose(q), he.X, he.cov[:6, :6], name)
        err = loc.centre - P
        assert np.linalg.norm(err) < 0.1, (name, err)
        assert np.all(np.abs(err / loc.std) < 3), (name, err, loc.std)


def test_one_image_is_refused():
    from symcal.errors import InputError

    with pytest.raises(InputError, match="at least 2"):
        locate_sphere(np.zeros((1, 3)), np.ones((1, 3)), np.eye(4)[None], np.eye(4), name="S9")


def _write_joints(path, names, q, groups=None):
    head = "image," + ("group," if groups else "") + ",".join(f"q{i}" for i in range(1, 7))
    rows = [head] + [f"{n}," + (f"{groups[k]}," if groups else "")
                     + ",".join(f"{v:.8f}" for v in qq) for k, (n, qq) in enumerate(zip(names, q))]
    path.write_text("\n".join(rows) + "\n")


def test_handeye_and_locate_commands_on_rendered_images(tmp_path, capsys):
    model = load_model("tx60")
    cam = Camera.ideal(f=800.0, width=640, height=480, dist=(-0.05, 0.02, 0.0, 0.0))
    cell = simulated_cell(model, cam, board_from_spec("chessboard:9x6:25"),
                          {"S1": SPHERES["S1"], "S2": SPHERES["S2"]}, seed=2)
    camera_to_file(cam, tmp_path / "cam.yaml")
    rng = np.random.default_rng(1)
    q = look_at_poses(model, _centre(cell), (520, 580), rng, 10, max_tilt=30, min_tilt=20)
    (tmp_path / "board").mkdir()
    names = [f"b{k}.png" for k in range(len(q))]
    for n, img in zip(names, board_images(cell, q, rng=rng, supersample=1)):
        cv2.imwrite(str(tmp_path / "board" / n), img)
    _write_joints(tmp_path / "board_joints.csv", names, q)
    he, tool = tmp_path / "he.json", tmp_path / "cell.toml"
    code = main(["camera", "handeye", "--model", "tx60", "--camera", str(tmp_path / "cam.yaml"),
                 "--board", "chessboard:9x6:25", "--joints", str(tmp_path / "board_joints.csv"),
                 *[str(tmp_path / "board" / n) for n in names], "--out", str(he),
                 "--out-model", str(tool)])
    assert code == 0, capsys.readouterr().out
    data = json.loads(he.read_text())
    X = np.array(data["mount"]["matrix"])
    ang, dist = _difference(X, cell.mount)
    assert dist < 0.5 and ang < 0.1, (dist, ang)  # a small camera, 10 rendered views
    sd = data["mount"]["std"]
    dt = X[:3, 3] - cell.mount[:3, 3]
    dr = np.degrees(cv2.Rodrigues(X[:3, :3] @ cell.mount[:3, :3].T)[0].ravel())
    assert np.all(np.abs(dt) < 3 * np.array([sd[k] for k in "xyz"])), (dt, sd)
    assert np.all(np.abs(dr) < 3 * np.array([sd[k] for k in ("rx", "ry", "rz")])), (dr, sd)
    # the model written carries the mount, and reproduces it (at any joints)
    user = load_model(str(tool))
    q0 = np.array([[10.0, 20, 90, 30, 40, 50]])
    T_user = Chain(user).tool_pose(q0)[0]
    T_want = Chain(model).flange_pose(q0)[0] @ X
    assert abs(data["tool"]["along_mm"]) < 1e-6
    assert np.allclose(T_user, T_want, atol=1e-6)
    assert "a6" in user.identified
    (tmp_path / "loc").mkdir()
    names, groups, qs = [], [], []
    for name in cell.spheres:
        q = look_at_poses(user, cell.spheres[name] + rng.normal(0, 3, 3),
                          150 + data["tool"]["along_mm"], rng, 4, max_tilt=30)
        for k, img in enumerate(sphere_images(cell, name, q, rng=rng)):
            names.append(f"{name}_{k}.png"), groups.append(name), qs.append(q[k])
            cv2.imwrite(str(tmp_path / "loc" / names[-1]), img)
    _write_joints(tmp_path / "loc_joints.csv", names, qs, groups)
    out = tmp_path / "spheres.csv"
    code = main(["locate", "--model", "tx60", "--camera", str(tmp_path / "cam.yaml"),
                 "--handeye", str(he), "--diameter", "25.4", "--joints",
                 str(tmp_path / "loc_joints.csv"), *[str(tmp_path / "loc" / n) for n in names],
                 "--out", str(out)])
    assert code == 0, capsys.readouterr().out
    got = spheres_from_csv(out)  # what plan --spheres reads
    for name, P in cell.spheres.items():
        assert np.linalg.norm(got[name] - P) < 0.3, (name, got[name] - P)
    # images of S1 only, with the joints of both: S2 is named as not located
    capsys.readouterr()
    s1 = [str(tmp_path / "loc" / n) for n in names if n.startswith("S1_")]
    assert main(["locate", "--model", "tx60", "--camera", str(tmp_path / "cam.yaml"),
                 "--handeye", str(he), "--diameter", "25.4", "--joints",
                 str(tmp_path / "loc_joints.csv"), *s1, "--out", str(tmp_path / "s1.csv")]) == 0
    assert "sphere(s) S2, of which no image was given" in capsys.readouterr().err
    # the model handeye wrote already carries the mount: it would count twice (the sphere
    # errors doubled, exit 0); refused, naming both files, nothing written
    capsys.readouterr()
    code = main(["locate", "--model", str(tool), "--camera", str(tmp_path / "cam.yaml"),
                 "--handeye", str(he), "--diameter", "25.4", "--joints",
                 str(tmp_path / "loc_joints.csv"), *[str(tmp_path / "loc" / n) for n in names],
                 "--out", str(tmp_path / "twice.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "already carries the camera mount" in err
    assert str(tool) in err and str(he) in err and not (tmp_path / "twice.csv").exists()


def test_locate_refuses_spheres_whose_images_disagree(tmp_path, capsys):
    """--diameter ten times too large (the distance scales with it): the images' centres are
    metres apart, which the command wrote with exit 0; now it names them, writes nothing of
    them, and exits 1. The right diameter: written, exit 0."""
    from symcal.cli.cell import SPREAD_SHARE

    assert main(["example-cell", "--out", str(tmp_path)]) == 0
    cam, he = tmp_path / "cam.yaml", tmp_path / "he.json"
    board = sorted(str(p) for p in (tmp_path / "board").glob("*.png"))
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:25", *board,
                 "--out", str(cam)]) == 0
    views = sorted(str(p) for p in (tmp_path / "handeye").glob("*.png"))
    main(["camera", "handeye", "--model", "tx60", "--camera", str(cam), "--board",
          "chessboard:9x6:25", "--joints", str(tmp_path / "handeye_joints.csv"), *views,
          "--out", str(he)])
    images = sorted(str(p) for p in (tmp_path / "locate").glob("*.png"))
    args = ["locate", "--model", "tx60", "--camera", str(cam), "--handeye", str(he),
            "--joints", str(tmp_path / "locate_joints.csv"), *images]
    capsys.readouterr()
    assert main([*args, "--diameter", "254", "--out", str(tmp_path / "bad.csv")]) == 1
    out, err = capsys.readouterr()
    assert "nothing written" in out and not (tmp_path / "bad.csv").exists()
    assert err.count("do not agree on one sphere") == 4
    assert main([*args, "--diameter", "25.4", "--out", str(tmp_path / "ok.csv")]) == 0
    out = capsys.readouterr().out
    spreads = [float(l.split("spread ")[1].split()[0]) for l in out.splitlines() if "spread" in l]
    assert len(spreads) == 4 and max(spreads) < 200 * SPREAD_SHARE  # stand-off ~176 mm
    assert len(spheres_from_csv(tmp_path / "ok.csv")) == 4
