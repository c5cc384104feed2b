"""plan --poses-out: a pose file a robot can run (order, approach poses, limits, image)."""

import csv
import json

import numpy as np

from symcal.cli.main import main
from symcal.kinematics.chain import Chain
from symcal.kinematics.model_toml import load_model
from symcal.measurements.campaign_csv import campaign_from_csv
from symcal.vision.camera import Camera, camera_to_file
from symcal.vision.render import render_sphere


def test_pose_file_of_a_plan(tmp_path, capsys):
    cam = Camera.ideal(f=1600.0, width=1280, height=960)
    camera_to_file(cam, tmp_path / "cam.yaml")
    (tmp_path / "spheres.csv").write_text(
        "name,x,y,z,std_x,std_y,std_z\nS1,420,-120,-150,0.01,0.01,0.03\n"
        "S2,420,120,-150,0.01,0.01,0.03\nS3,500,-60,-100,0.01,0.01,0.03\n")
    out, poses = tmp_path / "plan.csv", tmp_path / "poses.csv"
    code = main(["plan", "--model", "tx60", "--spheres", str(tmp_path / "spheres.csv"),
                 "--n-poses", "15", "--pairs", "3", "--candidates", "20", "--pair-candidates",
                 "40", "--standoffs", "150,200", "--random-draws", "0", "--quiet", "--out", str(out), "--poses-out",
                 str(poses), "--camera", str(tmp_path / "cam.yaml"), "--diameter", "25.4",
                 "--margin", "5"])
    assert code == 0, capsys.readouterr().err
    plan = campaign_from_csv(out)
    rows = list(csv.DictReader(line for line in poses.open() if not line.startswith("#")))
    meas = [r for r in rows if r["role"] == "measure"]
    # every plan row, once, in the plan's order
    assert [int(r["row"]) for r in meas] == list(range(1, plan.n_rows + 1))
    q = np.array([[float(r[f"q{i}"]) for i in range(1, 7)] for r in meas])
    assert np.allclose(q, plan.q, atol=1e-5)
    # an approach right before the first view of every group, and nowhere else
    first = {}
    for k, r in enumerate(rows):
        first.setdefault(r["group"], k)
    assert [k for k, r in enumerate(rows) if r["role"] == "approach"] == sorted(first.values())
    model = load_model("tx60")
    chain = Chain(model)
    for k in first.values():
        a, m = rows[k], rows[k + 1]
        Ta = chain.tool_pose([[float(a[f"q{i}"]) for i in range(1, 7)]])[0]
        Tm = chain.tool_pose([[float(m[f"q{i}"]) for i in range(1, 7)]])[0]
        assert np.allclose(Ta[:3, :3], Tm[:3, :3], atol=1e-6)   # same orientation
        assert np.allclose(Tm[:3, 3] - Ta[:3, 3], 100.0 * Tm[:3, 2], atol=1e-3)  # backed off
    # inside the limits with the margin
    allq = np.array([[float(r[f"q{i}"]) for i in range(1, 7)] for r in rows])
    lim = model.limits
    assert np.all(allq >= lim[:, 0] + 5) and np.all(allq <= lim[:, 1] - 5)
    assert all(r["within_margin"] == "true" for r in rows)
    # the expected image against the renderer: the disc's area gives its radius
    r0 = meas[0]
    h = float(r0["standoff_mm"])
    img = render_sphere(cam, [0.0, 0.0, h], 25.4)
    area = np.sum((img.astype(float) - 30.0) / (200.0 - 30.0))
    assert abs(np.sqrt(area / np.pi) - float(r0["radius_px"])) < 0.05
    ys, xs = np.nonzero(img > 115)
    assert abs(xs.mean() - float(r0["u"])) < 0.05 and abs(ys.mean() - float(r0["v"])) < 0.05
    data = json.loads(poses.with_suffix(".json").read_text())
    assert data["targets"] == len(rows) and data["below_margin"] == []
