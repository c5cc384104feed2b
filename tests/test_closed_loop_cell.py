"""The closed loop from an unknown cell (studies/closed_loop_cell.py, small settings): a
camera 5 mm and 3 deg off the nominal mount, spheres nobody measured, every image rendered;
calibrated, the parameters against the truth and the verification against the same images
solved with the true mount."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))


@pytest.mark.slow
def test_loop_from_an_unknown_cell():
    import closed_loop_cell as L

    res = L.run(0, camera=L.small_camera(), **L.SMALL)
    assert res["handeye"]["verdict"] == "arm errors"  # the first pass, on the nominal arm
    last = res["passes"][-1]
    assert last["verdict"] != "poor views" and last["moved_std"] < 1.0  # the alternation stops
    # the hand-eye's mount on the calibrated arm, against the truth, within 3 of its std
    # (the arm's covariance and the focal lengths' in it)
    assert max(map(abs, last["mount_z"].values())) < 3, last["mount_z"]
    # the focal lengths from the arm's motion: within 3 of their std of the true camera's
    assert abs(last["fx_error_px"]) < 3 * last["std"]["fx"]
    # the targets (a 640 x 480 camera, 20 hand-eye views, 40 poses): calibrated,
    # every parameter within 3 std of the truth (the roll and the stand-off too), the
    # verification within 1.2 times the same images' with the true mount
    assert res["loop"]["verdict"] == "calibrated"
    z = res["loop"]["z"]
    assert {"theta7", "d7", "a6"} <= set(z)
    assert max(map(abs, z.values())) < 3, z
    for k in ("gauge_mean_mm", "configuration_mean_mm"):
        assert res["ratio"][k] <= 1.2, (k, res["ratio"])
    assert res["held"]
