"""Closed loop from an unknown cell: camera, mount, spheres, plan, images, solve, verify.

A simulated TX60 cell (Table 2 arm errors) whose camera mount is off the
model's nominal tool by 5 mm and 3 deg (random directions), with spheres on
stands at positions nobody measured (the user's guesses are 15 mm off). Every
image is rendered (the analytic renderers) by the true arm and camera:

1. ``camera calibrate``: board views held by hand (not on the robot);
2. ``camera handeye``: board views from the robot, with its joints;
3. ``locate``: a few images of each sphere, taken by pointing the camera (with
   the mount just found) at the guesses;
4. ``plan`` on the model with the mount found and the spheres located, its
   pose file (approach poses, the joint-limit margin);
5. the planned poses rendered on the true cell and ``measure``\\d;
6. ``solve`` and ``verify`` (gauge moves and configuration scatter, against the truth).

The reference is the same campaign (the same images) solved by a user who
knew the true mount (in the frame the calibrated intrinsics define). Pass: the solve
is ``calibrated``, every identified parameter is within 3 std of the truth,
and the verification is within 1.2 times the reference's.

    MPLBACKEND=Agg python studies/closed_loop_cell.py [--seed 0] [--out paper_figures]
    python studies/closed_loop_cell.py --cells 8 --seed 0 --out DIR   # random cells

``--cells N`` runs the loop on N cells drawn by :func:`random_cell` (other mounts,
sphere layouts, noise levels, the small 640 x 480 / 40-pose setting or the study's)
and prints the table: verdict, max |error/std|, verification ratios.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from _common import parse, pyplot

from symcal.fit.identify import Identification, SolveOptions
from symcal.kinematics.chain import Chain
from symcal.kinematics.frames import mount_in_model
from symcal.kinematics.model_toml import load_model
from symcal.measurements.campaign import Campaign
from symcal.planning.candidates import CandidateSettings
from symcal.planning.plan import PlanSettings, plan_campaign
from symcal.planning.poses import pose_file_rows
from symcal.sim.cell import (board_images, gauge_far_ends, hand_held_pose, look_at_poses,
                             simulated_cell)
from symcal.sim.examples import EXAMPLE_CAMERA
from symcal.sim.truth import paper_deviations
from symcal.use.verify import verify_parameters
from symcal.vision.boards import board_from_spec, render_board
from symcal.vision.calibrate import calibrate_camera
from symcal.vision.camera import Camera
from symcal.vision.detect import measure_sphere
from symcal.vision.handeye import BoardView, _difference, hand_eye
from symcal.vision.handeye_io import model_with_mount, mount_tool
from symcal.vision.locate import locate_sphere
from symcal.vision.render import render_sphere

#: Hand-eye and solve rounds after the first solve, at most.
MAX_PASSES = 8
#: The robot's repeatability in the camera frame [mm]: the paper's centring noise.
SIGMA_MM = np.array([0.02, 0.02, 0.05])  # lateral, along the axis (SimulationSettings')

SPHERES = {"S1": [420.0, -120.0, -150.0], "S2": [420.0, 120.0, -150.0],
           "S3": [500.0, -60.0, -100.0], "S4": [500.0, 80.0, -120.0]}


def calibrate_step(cell, rng, n):
    """Hand-held board views (tilts 15-40 deg) -> the camera."""
    images = []
    for k in range(n):
        rv, tv = hand_held_pose(cell.board, rng, xy=(20.0, 15.0), z=(520.0, 600.0))
        images.append((f"cal{k}", render_board(cell.camera, cell.board, rv, tv, supersample=2,
                                                noise=cell.extra.get("noise", 1.0), rng=rng)))
    return calibrate_camera(images, cell.board, progress=False)


def handeye_views(cell, rng, n):
    """Board views from the robot (the corners found in rendered images)."""
    c = cell.board_pose[:3, :3] @ np.array([100.0, 62.5, 0]) + cell.board_pose[:3, 3]
    q = look_at_poses(cell.model, c, (480, 580), rng, n, max_tilt=35, min_tilt=15)
    views = []
    for k, (qq, img) in enumerate(zip(q, board_images(cell, q, noise=cell.extra.get("noise", 1.0), rng=rng))):
        found = cell.board.find(img)
        if not isinstance(found, str):
            views.append(BoardView(f"he{k}", qq, np.asarray(found[0], float).reshape(-1, 3),
                                   np.asarray(found[1], float).reshape(-1, 2)))
    return views


def _handeye_figures(he, cell, p_used=None):
    """The mount against the truth, both in the flange frame of the nominal last link
    (`p_used`: the arm the hand-eye ran on, whose ``a_n`` may hold part of the mount)."""
    X = he.X
    if p_used is not None:
        ch, q0 = Chain(cell.model), np.zeros((1, cell.model.n_joints))
        X = np.linalg.inv(ch.flange_pose(q0)[0]) @ ch.flange_pose(q0, p_used)[0] @ X
    ang, dist = _difference(X, cell.mount)
    return {"verdict": he.verdict, "reason": he.reason, "rotation_error_deg": ang,
            "translation_error_mm": dist, "std": he.std, "rms_px": he.rms_px,
            "methods": he.methods, "views": len(he.per_view_rms_px)}


def _render(cell, q, P_base, rng):
    """Sphere images at poses `q` of points `P_base` on the true cell (the robot's
    repeatability in the camera frame added)."""
    T = cell.camera_pose(q)
    m_true = np.einsum("mji,mj->mi", T[:, :3, :3], np.asarray(P_base) - T[:, :3, 3])
    k = cell.extra.get("noise", 1.0)
    m_true = m_true + rng.normal(0, 1, m_true.shape) * SIGMA_MM * k  # the robot's repeatability
    return [render_sphere(cell.camera, c, cell.diameter, noise_sigma=2.0 * k, blur_sigma=0.6,
                          rng=rng) for c in m_true]


def _measure_images(images, camera, diameter):
    xyz, std, ok = [], [], []
    for img in images:
        m = measure_sphere(img, camera, diameter)
        xyz.append(m.xyz), std.append(m.std_xyz), ok.append(m.ok)
    return np.array(xyz), np.array(std), np.array(ok)


def _measure(cell, camera, q, P_base, rng):
    """Render sphere images at poses `q` of points `P_base` on the true cell; measure them."""
    return _measure_images(_render(cell, q, P_base, rng), camera, cell.diameter)


def locate_step(cell, camera, he, user, rng, n, guess_mm):
    out = {}
    for name, P in cell.spheres.items():
        guess = P + rng.normal(0, guess_mm / np.sqrt(3), 3)
        q = look_at_poses(user, guess, 180.0, rng, n, max_tilt=30)
        xyz, std, ok = _measure(cell, camera, q, np.repeat(P[None], n, 0), rng)
        F = Chain(cell.model).flange_pose(q[ok])
        out[name] = locate_sphere(xyz[ok], std[ok], F, he.X, he.cov[:6, :6], name)
    return out


def campaign_step(cell, camera, model, spheres, st, cs, rng):
    """Plan on `model` and `spheres`, render the plan on the true cell, measure it.

    Returns the plan, the measured campaign and ``remeasure(camera) -> campaign``:
    the same images measured with another camera file."""
    plan = plan_campaign(model, spheres, st, cs)
    c = plan.campaign
    T = Chain(model).tool_pose(c.q)
    P = np.einsum("nij,nj->ni", T[:, :3, :3], c.xyz) + T[:, :3, 3]  # where the model looks
    for g in c.sphere_groups:
        P[(c.group == g) & (c.kind == "point")] = cell.spheres[g]
    P = gauge_far_ends(P, c.kind, c.group, c.length)  # the gauge has its length exactly
    images = _render(cell, c.q, P, rng)

    def remeasure(cam):
        xyz, std, ok = _measure_images(images, cam, cell.diameter)
        if not ok.all():
            raise SystemExit(f"{(~ok).sum()} planned images not measured")
        lateral = np.sqrt(0.5 * (std[:, 0] ** 2 + std[:, 1] ** 2))
        return Campaign(c.kind, c.group, c.q, xyz, c.length, c.line, "<rendered plan>",
                        np.column_stack([lateral, std[:, 2]])).validate()

    return plan, remeasure(camera), remeasure


def _truth_in_camera(cell, cam, nominal):
    """The true cell with its mount in the frame the calibrated intrinsics define.

    A principal point off by ``dc`` px tilts the camera frame the user measures
    in by ``dc / f`` (the image centre is the optical axis); the tool's angles are
    identified in that frame, so that is their truth. Returns the true model."""
    import cv2

    d = (cell.camera.K[:2, 2] - cam.K[:2, 2]) / cam.f
    R_c = cv2.Rodrigues(np.array([-d[1], d[0], 0.0]))[0]  # true camera frame -> calibrated
    X = cell.mount.copy()
    X[:3, :3] = X[:3, :3] @ R_c.T
    values, _ = mount_in_model(nominal, X)
    return cell.truth.with_deviations({k: v - cell.truth.value(k) for k, v in values.items()})


def solve_and_verify(model, campaign, truth):
    r = Identification(model, campaign).solve(SolveOptions(prior="fixed"))
    p_test = model.with_deviations(r.deviations()).nominal_vector()
    p_true = truth.nominal_vector()
    z = {n: (r.parameters[n]["deviation"] - (truth.value(n) - model.value(n)))
         / (r.parameters[n]["std"] or np.nan) for n in model.identified}
    v = verify_parameters(model, p_test, p_true)
    return r, z, {"gauge_mean_mm": v["gauge"]["mean_mm"], "gauge_max_mm": v["gauge"]["max_mm"],
                  "configuration_mean_mm": v["configuration"]["mean_mm"],
                  "configuration_max_mm": v["configuration"]["max_mm"]}


def _cell(seed, camera, spheres, mount, noise):
    nominal = load_model("tx60")
    if camera is None:
        c = EXAMPLE_CAMERA
        camera = Camera(np.array(c["K"]), np.array(c["dist"]), c["width"], c["height"])
    arm = {k: v for k, v in paper_deviations().items() if not k.endswith("7")}
    cell = simulated_cell(nominal, camera, board_from_spec("chessboard:9x6:25"), spheres,
                          deviations=arm, mount_mm=mount[0], mount_deg=mount[1], seed=seed + 100)
    cell.extra["noise"] = noise
    return nominal, camera, cell


def run(seed=0, camera=None, n_calib=12, n_handeye=20, n_locate=5, guess_mm=15.0,
        n_poses=60, n_pairs=10, candidates=120, pair_candidates=200, spheres=SPHERES,
        mount=(5.0, 3.0), noise=1.0):
    """The whole loop; returns the figures (see the module). `noise` scales the images'
    noise and the robot's repeatability."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    nominal, camera, cell = _cell(seed, camera, spheres, mount, noise)
    out = {"seed": seed, "mount_off_nominal": dict(zip(("rotation_deg", "translation_mm"),
                                                       _difference(Chain(nominal).tool_transform(),
                                                                   cell.mount))),
           "settings": {"camera": f"{camera.width}x{camera.height}", "n_poses": n_poses,
                        "n_pairs": n_pairs, "noise": noise, "mount": list(mount),
                        "spheres": {k: list(map(float, v)) for k, v in spheres.items()}}}
    cal = calibrate_step(cell, rng, n_calib)
    cam = cal.camera
    out["camera"] = {"rms_px": cal.rms_px, "fx_error_px": float(cam.K[0, 0] - camera.K[0, 0]),
                     "fx_std_px": cal.std["fx"], "cx_error_px": float(cam.K[0, 2] - camera.K[0, 2])}
    views = handeye_views(cell, rng, n_handeye)
    truth = _truth_in_camera(cell, cam, nominal)
    focal_std = (cal.std["fx"], cal.std["fy"])  # what camera calibrate reports
    he = hand_eye(views, cam, nominal, focal_std=focal_std)
    out["handeye"] = _handeye_figures(he, cell)
    values, _, _ = mount_tool(he, nominal)
    user = model_with_mount(nominal, values, name="TX60 with the hand-eye mount")
    located = locate_step(cell, cam, he, user, rng, n_locate, guess_mm)
    out["locate"] = {g: {"error_mm": (loc.centre - cell.spheres[g]).tolist(),
                         "std_mm": loc.std.tolist()} for g, loc in located.items()}
    st = PlanSettings(n_poses=n_poses, n_pairs=n_pairs, random_draws=0, seed=seed)
    cs = CandidateSettings(views_per_sphere=candidates, pair_views=pair_candidates, seed=seed,
                           limit_margin=5.0)
    plan, camp, remeasure = campaign_step(cell, cam, user,
                                          {g: l.centre for g, l in located.items()}, st, cs, rng)
    rows, summary = pose_file_rows(user, plan.campaign, cam, cell.diameter)
    out["pose_file"] = {k: summary[k] for k in ("targets", "approaches", "below_margin")}
    # the first solve frees the camera's roll (the paper's form: theta7 instead of a6), which
    # the hand-eye on the nominal arm gets degrees wrong
    first = model_with_mount(nominal, values, free_roll=True)
    r, z, ver = solve_and_verify(first, camp, truth)
    out["first_solve"] = {"verdict": r.verdict, "reason": r.verdict_reason,
                          "max_abs_z": float(max(map(abs, z.values()))), "verification": ver}
    r, z, ver, camp, out["passes"] = _passes(nominal, first, (r, z, ver), views, cam, camp,
                                             remeasure, truth, cell, focal_std)
    out["loop"] = {"verdict": r.verdict, "max_abs_z": float(max(map(abs, z.values()))),
                   "z": z, "verification": ver}
    _references(out, nominal, values, truth, camp, remeasure(cam))
    out["time_s"] = time.perf_counter() - t0
    return out


def _passes(nominal, first, solved, views, cam, camp, remeasure, truth, cell, focal_std):
    """Hand-eye on the calibrated arm (its covariance propagated, the focal lengths refined),
    the images measured again with the refined camera, solve; until the mount stays."""
    (r, z, ver), model, passes = solved, first, []
    for _ in range(MAX_PASSES):  # the mount again, the same views on the calibrated arm
        if not r.success:
            break
        cal = model.with_deviations(r.deviations())
        he = hand_eye(views, cam, model, cal.nominal_vector(), arm_cov=r.covariance,
                      focal_std=focal_std)
        new, sd, _ = mount_tool(he, cal)
        sd_views = mount_tool(replace(he, cov=he.extra["cov_views"]), cal)[1]
        off = {k: new[k] - truth.value(k) for k in new}
        moved = max(abs(new[k] - model.value(k)) / max(sd[k], 1e-9) for k in new)
        model = model_with_mount(nominal, new, name="TX60 with the hand-eye mount")
        camp = remeasure(he.camera)
        r, z, ver = solve_and_verify(model, camp, truth)
        passes.append({**_handeye_figures(he, cell, cal.nominal_vector()), "moved_std": moved,
                       "fx_change_px": float(he.camera.K[0, 0] - cam.K[0, 0]),
                       "fx_error_px": float(he.camera.K[0, 0] - cell.camera.K[0, 0]),
                       "mount_z": {k: off[k] / sd[k] for k in off},
                       "mount_z_views_only": {k: off[k] / sd_views[k] for k in off},
                       "max_abs_z": float(max(map(abs, z.values()))), "verification": ver})
        if he.verdict != "poor views" and moved < 1.0:
            break
    if passes:  # the mount's roll and stand-off held by the hand-eye's prior, not fixed
        n = nominal.n_joints
        model = model_with_mount(nominal, new, name="TX60 with the hand-eye mount",
                                 prior={k: sd[k] for k in (f"theta{n + 1}", f"d{n + 1}")})
        r, z, ver = solve_and_verify(model, camp, truth)
        passes[-1]["prior_solve"] = {"max_abs_z": float(max(map(abs, z.values()))),
                                     "verification": ver}
    return r, z, ver, camp, passes


def _references(out, nominal, values, truth, camp, camp_calibrate):
    """The reference: the same images solved by a user who knew the mount (and so the
    spheres' start), measured with the same camera; also with `camera calibrate`'s."""
    true_values = {k: truth.value(k) for k in values}
    ref_model = model_with_mount(nominal, true_values, name="TX60 with the true mount")
    for key, c in (("reference", camp), ("reference_calibrate_camera", camp_calibrate)):
        r_ref, z_ref, ver_ref = solve_and_verify(ref_model, c, truth)
        out[key] = {"verdict": r_ref.verdict, "z": z_ref, "verification": ver_ref,
                    "max_abs_z": float(max(map(abs, z_ref.values())))}
    ver, ref = out["loop"]["verification"], out["reference"]["verification"]
    out["ratio"] = {k: ver[k] / ref[k] for k in ver}
    ref_c = out["reference_calibrate_camera"]["verification"]
    out["ratio_calibrate_camera"] = {k: ver[k] / ref_c[k] for k in ver}
    out["held"] = bool(out["loop"]["verdict"] == "calibrated" and out["loop"]["max_abs_z"] < 3
                       and all(v <= 1.2 for k, v in out["ratio"].items() if "mean" in k))


def figure(res, path):
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    z = res["loop"]["z"]
    a.bar(range(len(z)), list(z.values()), color="C0")
    a.axhline(3, color="k", ls=":"), a.axhline(-3, color="k", ls=":")
    a.set_xticks(range(len(z)), list(z), rotation=90, fontsize=7)
    a.set_ylabel("(identified - true) / std")
    a.set_title("the loop from an unknown cell: every parameter")
    keys = ["gauge_mean_mm", "configuration_mean_mm"]
    x = np.arange(len(keys))
    b.bar(x - 0.2, [res["loop"]["verification"][k] * 1e3 for k in keys], 0.4,
          label="unknown cell (hand-eye, locate)")
    b.bar(x + 0.2, [res["reference"]["verification"][k] * 1e3 for k in keys], 0.4,
          label="true mount (the same images)")
    b.set_xticks(x, ["gauge moves", "configuration scatter"])
    b.set_ylabel("mean error [µm]")
    b.legend(fontsize=8, loc="lower center")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


#: The small setting of tests/test_closed_loop_cell.py: a 640 x 480 camera, 40 poses.
SMALL = {"n_calib": 8, "n_handeye": 20, "n_locate": 4, "n_poses": 40, "n_pairs": 8,
         "candidates": 40, "pair_candidates": 80}


def small_camera():
    return Camera.ideal(f=800.0, width=640, height=480, dist=(-0.05, 0.02, 0.0, 0.0))


def random_cell(seed):
    """The settings of a cell nobody tuned for: a mount 1-10 mm and 0.5-5 deg off, 3-5
    spheres anywhere in the arm's cell (at least 80 mm apart), the images' noise and the
    robot's repeatability times 0.5-2, the small or the study's camera and campaign."""
    rng = np.random.default_rng(10_000 + seed)
    n = int(rng.integers(3, 6))
    spheres = {}
    while len(spheres) < n:
        c = np.array([rng.uniform(380, 540), rng.uniform(-160, 160), rng.uniform(-180, -80)])
        if all(np.linalg.norm(c - v) >= 80 for v in spheres.values()):
            spheres[f"S{len(spheres) + 1}"] = c.tolist()
    kw = {"seed": seed, "spheres": spheres, "noise": float(rng.uniform(0.5, 2.0)),
          "mount": (float(rng.uniform(1, 10)), float(rng.uniform(0.5, 5)))}
    if rng.uniform() < 0.5:
        kw.update(camera=small_camera(), **SMALL)
    return kw


def _row(res) -> dict:
    z = res["loop"]["z"]
    worst = max(z, key=lambda k: abs(z[k]))
    st = res["settings"]
    return {"seed": res["seed"], "camera": st["camera"], "poses": st["n_poses"],
            "mount": f"{st['mount'][0]:.1f} mm / {st['mount'][1]:.1f} deg",
            "spheres": len(st["spheres"]), "noise": st["noise"], "verdict": res["loop"]["verdict"],
            "max_z": abs(z[worst]), "worst": worst, "n_z": len(z),
            "gauge": res["ratio"]["gauge_mean_mm"], "configuration": res["ratio"]["configuration_mean_mm"],
            "gauge_vs_calibrate_camera": res["ratio_calibrate_camera"]["gauge_mean_mm"],
            "configuration_vs_calibrate_camera":
                res["ratio_calibrate_camera"]["configuration_mean_mm"],
            "held": res["held"], "time_s": res["time_s"]}


def table(rows) -> str:
    out = ["| seed | camera | poses | mount off | spheres | noise | verdict | max abs z (of n) "
           "| gauge ratio | config. ratio | held |", "|" + "---|" * 11]
    for r in rows:
        out.append(f"| {r['seed']} | {r['camera']} | {r['poses']} | {r['mount']} | {r['spheres']} "
                   f"| {r['noise']:.2f} | {r['verdict']} | {r['max_z']:.2f} {r['worst']} "
                   f"({r['n_z']}) | {r['gauge']:.2f} | {r['configuration']:.2f} | {r['held']} |")
    return "\n".join(out)


def main(argv=None):
    args = parse(__doc__, argv, cells=(int, 0, "also run this many random cells (random_cell), "
                                       "seeds --seed.. --seed+N-1; writes closed_loop_cells.json"))
    out = Path(args.out)
    if args.cells:
        rows = []
        for k in range(args.cells):
            kw = random_cell(args.seed + k)
            try:
                rows.append(_row(run(**kw)))
            except (Exception, SystemExit) as exc:  # noqa: BLE001 - a cell that fails counts
                rows.append({"seed": kw["seed"], "camera": "-", "poses": "-", "mount": "-",
                             "spheres": len(kw["spheres"]), "noise": kw["noise"],
                             "verdict": f"failed: {type(exc).__name__}: {str(exc)[:60]}", "max_z": float("nan"), "worst": "",
                             "n_z": 0, "gauge": float("nan"), "configuration": float("nan"),
                             "held": False, "time_s": 0.0})
            print(table(rows[-1:]).splitlines()[-1], flush=True)
        (out / "closed_loop_cells.json").write_text(json.dumps(rows, indent=1))
        print(table(rows))
        return
    res = run(args.seed)
    (out / "closed_loop_cell.json").write_text(json.dumps(res, indent=1))
    figure(res, out / "closed_loop_cell.png")
    h, lp, ref = res["handeye"], res["loop"], res["reference"]
    print(f"mount off nominal: {res['mount_off_nominal']['translation_mm']:.2f} mm, "
          f"{res['mount_off_nominal']['rotation_deg']:.2f} deg")
    print(f"camera calibrate: rms {res['camera']['rms_px']:.3f} px, fx "
          f"{res['camera']['fx_error_px']:+.2f} px off (std {res['camera']['fx_std_px']:.2f})")
    print(f"handeye: {h['verdict']}, error {h['translation_error_mm']:.4f} mm, "
          f"{h['rotation_error_deg']:.4f} deg from {h['views']} rendered views")
    for g, v in res["locate"].items():
        print(f"locate {g}: error {np.linalg.norm(v['error_mm']):.4f} mm "
              f"(std {' '.join(f'{s:.4f}' for s in v['std_mm'])})")
    print(f"pose file: {res['pose_file']}")
    for k, p in enumerate(res["passes"]):
        print(f"pass {k + 2}: hand-eye {p['verdict']} on the calibrated arm (moved {p['moved_std']:.1f}"
              f" std; mount max |error/std| {max(map(abs, p['mount_z'].values())):.2f}, views' "
              f"std alone {max(map(abs, p['mount_z_views_only'].values())):.1f}; fx "
              f"{p['fx_error_px']:+.3f} px off the true camera), solve max |error/std| "
              f"{p['max_abs_z']:.2f}")
    print(f"loop: {lp['verdict']}, max |error/std| {lp['max_abs_z']:.2f}; reference: "
          f"{ref['verdict']}, max |error/std| {ref['max_abs_z']:.2f}")
    for k, v in res["ratio"].items():
        print(f"  {k}: {lp['verification'][k]:.4f} mm vs {ref['verification'][k]:.4f} mm "
              f"(ratio {v:.2f})")
    for k, v in res["ratio_calibrate_camera"].items():
        print(f"  {k} against the true mount measured with camera calibrate's file: ratio {v:.2f}")
    print(f"held: {res['held']} ({res['time_s']:.0f} s)")


if __name__ == "__main__":
    main()
