"""symcal camera calibrate recovers a synthetic camera from rendered chessboard views."""

import numpy as np
import pytest

from symcal.cli.main import main
from symcal.errors import InputError
from symcal.vision.calibrate import Board, board_from_spec, render_chessboard
from symcal.vision.camera import Camera, camera_from_file

TRUE = Camera(np.array([[900.0, 0, 402.7], [0, 903.0, 296.4], [0, 0, 1]]),
              np.array([-0.11, 0.06, 0.0008, -0.0004, 0.0]), 800, 600)
BOARD = Board(9, 6, 20.0)


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    import cv2
    d = tmp_path_factory.mktemp("board")
    rng = np.random.default_rng(0)
    paths = []
    for k in range(20):  # varied tilts (15-45 deg) filling most of the frame
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        rv = axis / np.linalg.norm(axis) * np.radians(rng.uniform(15, 45))
        R, _ = cv2.Rodrigues(rv)
        centre = np.array([4 * 20.0, 2.5 * 20.0, 0.0])
        tv = np.array([rng.uniform(-30, 30), rng.uniform(-25, 25), rng.uniform(300, 380)]) - R @ centre
        img = render_chessboard(TRUE, BOARD, rv, tv, supersample=2, noise=1.0, rng=rng)
        p = d / f"view{k:02d}.png"
        cv2.imwrite(str(p), img)
        paths.append(str(p))
    return paths


def test_recovers_intrinsics(views, tmp_path, capsys):
    out = tmp_path / "cam.yaml"
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:20", *views,
                 "--out", str(out)]) == 0
    assert "reprojection RMS" in capsys.readouterr().out
    cam = camera_from_file(out)
    assert (cam.width, cam.height) == (800, 600)
    assert abs(cam.K[0, 0] / TRUE.K[0, 0] - 1) <= 1e-3
    assert abs(cam.K[1, 1] / TRUE.K[1, 1] - 1) <= 1e-3
    assert abs(cam.K[0, 2] - TRUE.K[0, 2]) <= 0.5 and abs(cam.K[1, 2] - TRUE.K[1, 2]) <= 0.5
    assert np.allclose(cam.dist[:2], TRUE.dist[:2], atol=0.01)


def test_missing_board_and_bad_specs(views, tmp_path, capsys):
    import cv2
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((600, 800), 128, np.uint8))
    out = tmp_path / "cam.json"
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:20", *views[:5], str(blank),
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "blank.png: no 9x6 chessboard found" in err and out.exists()
    assert camera_from_file(out).width == 800
    for spec in ("chessboard:9x6", "chessboard:6x6:20", "chessboard:9x6:-1", "charuco:9x6:20"):
        with pytest.raises(InputError, match="--board"):
            board_from_spec(spec)
    good = tmp_path / "keep.yaml"
    good.write_text("keep")
    assert main(["camera", "calibrate", "--board", "chessboard:9x6:20", str(blank), str(blank),
                 "--out", str(good)]) == 2
    assert "found in 0 of 2 images" in capsys.readouterr().err
    assert good.read_text() == "keep"
