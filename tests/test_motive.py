"""The OptiTrack Motive CSV importer: a take written in Motive's export layout (format
1.23, as OptiTrack's "Data Export: CSV" page describes it) from a simulated campaign,
read back and solved."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from symcal.errors import CampaignError
from symcal.fit.identify import Identification
from symcal.kinematics.chain import Chain
from symcal.kinematics.model_toml import load_model
from symcal.measurements.importers.motive import campaign_from_motive, read_motive_csv
from symcal.measurements.tracker import quaternion_from_rotation, rotation_from_quaternion
from symcal.sim.tracker import (TrackerSettings, place_stations, random_joint_angles,
                                target_nest, tracker_campaign_from_flanges)
from symcal.sim.truth import random_deviations

RATE, HOLD, MOVE = 120.0, 0.5, 0.5  # Hz; s at each pose; s between poses


def _write_take(path, c, rng, units="Meters", jitter=0.02, occlude=()):
    """A Motive CSV of the rigid body 'Probe' (the rows' pose) and its marker 'Probe:M1'
    (the position, 30 mm off), holding still HOLD s at every pose of `c`; `occlude`: poses
    whose frames leave the body empty. Returns the joint log's windows."""
    scale = {"Meters": 1e-3, "Millimeters": 1.0}[units]
    head = ["Format Version", "1.23", "Take Name", "Take 1", "Capture Frame Rate", "120.000000",
            "Rotation Type", "Quaternion", "Length Units", units, "Coordinate Space", "Global"]
    cols = 2 + 4 + 3 + 1 + 3
    types = ["", "Type"] + ["Rigid Body"] * 8 + ["Marker"] * 3
    names = ["", "Name"] + ["Probe"] * 8 + ["Probe:M1"] * 3
    ids = ["", "ID"] + ["1"] * 8 + ["2"] * 3
    what = ["", ""] + ["Rotation"] * 4 + ["Position"] * 3 + ["Mean Marker Error"] + \
        ["Position"] * 3
    axis = ["Frame", "Time (Seconds)", "X", "Y", "Z", "W", "X", "Y", "Z", "", "X", "Y", "Z"]
    frames, windows, t, k = [], [], 0.0, 0
    for i in range(c.n_rows):
        R = rotation_from_quaternion(c.quat[i])
        m1 = c.xyz[i] + R @ np.array([30.0, 0.0, 0.0])
        n = int(HOLD * RATE)
        windows.append((t + 0.05, t + HOLD - 0.05))
        for _ in range(n):
            row = [str(k), f"{t:.6f}"]
            if i in occlude:
                row += [""] * (cols - 2)
            else:
                q = c.quat[i]
                row += [repr(float(v)) for v in (q[1], q[2], q[3], q[0])]
                row += [repr(float(v)) for v in (c.xyz[i] + rng.normal(0, jitter, 3)) * scale]
                m1n = (m1 + rng.normal(0, jitter, 3)) * scale
                row += ["0.0001"] + [repr(float(v)) for v in m1n]
            frames.append(row)
            t, k = t + 1 / RATE, k + 1
        t += MOVE
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        for r in ([head], [[]], [types], [names], [ids], [what], [axis], frames):
            w.writerows(r)
    return windows


def _log(path, q, windows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_start", "time_end"] + [f"q{j + 1}" for j in range(q.shape[1])])
        for qi, (a, b) in zip(q, windows):
            w.writerow([a, b, *qi])


def _campaign(n=40, seed=0):
    m = load_model("tx60")
    true = m.with_deviations(random_deviations(m, np.random.default_rng(seed)))
    rng = np.random.default_rng(seed + 1)
    q = random_joint_angles(m, n, rng)
    c = tracker_campaign_from_flanges(
        q, Chain(true).flange_pose(q), place_stations(1, 2500.0, rng), target_nest(1, rng),
        TrackerSettings(kind="tracker_pose", sigma=0.0, ppm=0.0, sigma_angle=0.0), rng,
        [np.eye(3)])
    return m, c


def test_motive_take_imported_and_solved(tmp_path):
    m, c = _campaign()
    rng = np.random.default_rng(5)
    win = _write_take(tmp_path / "take.csv", c, rng, occlude={3})
    _log(tmp_path / "log.csv", c.q, win)
    got, comments = campaign_from_motive([tmp_path / "take.csv"], [tmp_path / "log.csv"],
                                         n_joints=6)
    body = np.flatnonzero(got.kind == "tracker_pose")
    marker = np.flatnonzero(got.kind == "tracker")
    assert len(body) == c.n_rows - 1 and len(marker) == c.n_rows - 1  # pose 3 occluded
    keep = np.delete(np.arange(c.n_rows), 3)
    # the mean of ~48 frames of 0.02 mm jitter: within 4 of its sd (0.003 mm)
    np.testing.assert_allclose(got.xyz[body], c.xyz[keep], atol=4 * 0.02 / np.sqrt(48))
    np.testing.assert_allclose(np.abs(np.sum(got.quat[body] * c.quat[keep], axis=1)), 1.0,
                               atol=1e-12)
    assert set(got.group) == {"S1/Probe", "S1/Probe:M1"}
    assert "2 (pose, object) pairs" in comments[0]  # the body and its marker
    r = Identification(m, got).solve()
    assert r.verdict == "calibrated", r.verdict_reason
    off = np.array(r.instruments["targets"]["Probe:M1"]["offset_mm"]) - \
        np.array(r.instruments["targets"]["Probe"]["offset_mm"])
    assert abs(np.linalg.norm(off) - 30.0) < 0.01


def test_motive_units_and_bad_exports(tmp_path):
    m, c = _campaign(n=3)
    rng = np.random.default_rng(0)
    _write_take(tmp_path / "mm.csv", c, rng, units="Millimeters", jitter=0.0)
    _write_take(tmp_path / "m.csv", c, rng, units="Meters", jitter=0.0)
    a, b = read_motive_csv(tmp_path / "mm.csv"), read_motive_csv(tmp_path / "m.csv")
    np.testing.assert_allclose(a["objects"]["Probe"]["position"],
                               b["objects"]["Probe"]["position"], rtol=1e-12)
    text = (tmp_path / "m.csv").read_text()
    for old, new, words in (("Quaternion", "XYZ", "Quaternion"), ("Meters", "Furlongs", "units"),
                            ("Format Version", "Version", "Format Version")):
        (tmp_path / "bad.csv").write_text(text.replace(old, new, 1))
        with pytest.raises(CampaignError, match=words):
            read_motive_csv(tmp_path / "bad.csv")
    (tmp_path / "log.csv").write_text("start,end,q1\n0,1,2\n")
    with pytest.raises(CampaignError, match="time_start"):
        campaign_from_motive([tmp_path / "m.csv"], [tmp_path / "log.csv"])


def test_cli_import_motive(tmp_path, capsys):
    from symcal.cli.main import main

    m, c = _campaign(n=12)
    win = _write_take(tmp_path / "take.csv", c, np.random.default_rng(1))
    _log(tmp_path / "log.csv", c.q, win)
    assert main(["import", "motive", "--take", str(tmp_path / "take.csv"), "--poses",
                 str(tmp_path / "log.csv"), "--station", "east", "--out",
                 str(tmp_path / "c.csv")]) == 0
    assert "24 rows (12 tracker_pose, 12 tracker)" in capsys.readouterr().out
    from symcal.measurements.campaign_csv import campaign_from_csv
    assert campaign_from_csv(tmp_path / "c.csv", 6).stations == ("east",)
    assert main(["import", "motive", "--take", str(tmp_path / "take.csv"), "--out",
                 str(tmp_path / "c2.csv"), "--poses", str(tmp_path / "log.csv"), "--poses",
                 str(tmp_path / "log.csv")]) == 2


def test_a_window_that_reaches_into_the_next_pose_is_named(tmp_path):
    """Joint-log windows 0.7 s too wide each way reach into the neighbouring poses: their
    frames' positions spread by the distance between the poses (metres), far beyond the
    camera's noise in the other windows, and the import names the line instead of averaging
    two poses into one (the solve then said poor fit, tracker RMS 164 mm)."""
    from symcal.errors import CampaignError

    m, c = _campaign(n=12)
    win = _write_take(tmp_path / "take.csv", c, np.random.default_rng(1))
    _log(tmp_path / "ok.csv", c.q, win)
    campaign_from_motive([tmp_path / "take.csv"], [tmp_path / "ok.csv"], n_joints=6)
    wide = [(a - 0.7, b + 0.7) for a, b in win]
    _log(tmp_path / "wide.csv", c.q, wide)
    with pytest.raises(CampaignError, match="the robot moved within the window") as e:
        campaign_from_motive([tmp_path / "take.csv"], [tmp_path / "wide.csv"], n_joints=6)
    assert "wide.csv" in str(e.value)
    one = list(win)
    one[5] = (win[5][0], win[5][1] + 0.7)  # one window into the next pose: its line named
    _log(tmp_path / "one.csv", c.q, one)
    with pytest.raises(CampaignError, match="the robot moved within the window") as e:
        campaign_from_motive([tmp_path / "take.csv"], [tmp_path / "one.csv"], n_joints=6)
    assert "one.csv, line 7" in str(e.value)
