"""``paper_figures/README.md``, rendered from the studies' JSONs (so its numbers cannot go stale).

``render(folder) -> str``. ``tests/test_paper_figures.py`` checks that the
committed README equals the rendering of the committed JSONs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _load(folder: Path, name: str):
    p = folder / f"{name}.json"
    return json.loads(p.read_text()) if p.exists() else None


def _um(x):
    return f"{x * 1e3:.1f} µm"


def _rows(f: Path) -> list:
    rows = []
    v = _load(f, "vision_accuracy")
    if v:
        n = v["no distortion"]
        d = next((x for k, x in v.items() if k != "no distortion"), n)
        rows.append((
            "Fig. 6: the sphere's edge fitted in the image, its centre",
            "the ellipse centre is not the projected sphere centre off axis; the paper fits the edge",
            f"exact cone centre: lateral rms {n['lateral_rms_mm'] * 1e3:.2f} µm (no distortion), "
            f"{d['lateral_rms_mm'] * 1e3:.2f} µm (distortion); naive ellipse centre: "
            f"{n['naive_lateral_rms_mm'] * 1e3:.0f} µm",
            "agrees: the naive centre is biased off axis; the cone centre removes the bias",
            "[fig06_edge_fit.png](fig06_edge_fit.png), [vision_bias.png](vision_bias.png)"))
    v = _load(f, "fig07_initial_centre")
    if v:
        m = v["median_error_mm_by_angle"]
        rows.append((
            "Fig. 7: the initial centre from two optical axes",
            "the midpoint of the common perpendicular of two axes starts the search",
            f"median distance from the true centre: {next(iter(m.values())):.1f} mm for near-parallel "
            f"axes, {list(m.values())[-1]:.1f} mm for axes {list(m)[-1]} apart; symcal's pair: within "
            f"{v['symcal_initial_error_max_mm']:.1f} mm",
            "agrees; the error is the nominal model's (Table 2 deviations), not the noise's",
            "[fig07_initial_centre.png](fig07_initial_centre.png)"))
    v = _load(f, "fig08_collapse")
    if v and "final" in v:
        u, b = v["final"]["unbounded"], v["final"]["bounded"]
        rows.append((
            "Fig. 8: point constraints alone collapse to zero length",
            "without a length reference a2 and d4 run to zero (a special solution)",
            f"no bounds: a2 {u['a2']:.3f} mm, d4 {u['d4']:.3f} mm (IPOPT says {u['status']}); "
            f"default bounds: a2 {b['a2']:.1f}, d4 {b['d4']:.1f} mm, at the bound, verdict "
            f"'{b['verdict']}'",
            "agrees; symcal also refuses to call either a calibration",
            "[fig08_collapse.png](fig08_collapse.png)"))
    v = _load(f, "fig09_focus")
    if v:
        fx, ch = v["fixed focus (150 mm)"], v["changed focus (150 / 200 mm)"]
        rows.append((
            "Fig. 9: fixed against changed focus",
            "one focal length leaves joint 5 and the camera poorly identified",
            f"condition number {fx['condition_number']:.0f} (150 mm only) against "
            f"{ch['condition_number']:.0f} (150/200 mm); std theta7 {fx['std']['theta7'] * 1e3:.1f} "
            f"against {ch['std']['theta7'] * 1e3:.2f} mdeg",
            "agrees: fixed focus is worse",
            "[fig09_focus.png](fig09_focus.png)"))
    v = _load(f, "fig10_fig12_noise")
    if v:
        p, c = v["point only (Fig. 10)"]["0.02"], v["point + distance (Fig. 12)"]["0.02"]
        others = max(x for k, x in p.items() if k not in ("a2", "d4"))
        rows.append((
            "Figs. 10 and 12: point-only against combined, over noise levels",
            "point-only errors concentrate in a2 and d4, in proportion to their lengths; the "
            "combined method removes them",
            f"σ = 0.02 mm, point only: a2 {p['a2']:.3f}, d4 {p['d4']:.3f} mm (ratio "
            f"{p['d4'] / p['a2']:.3f}; 310/290 = 1.069), every other parameter ≤ {others:.3f}; "
            f"combined: a2 {_um(c['a2'])}, d4 {_um(c['d4'])}",
            "agrees",
            "[fig10_fig12_noise.png](fig10_fig12_noise.png)"))
    v = _load(f, "fig11_scale_drift")
    if v:
        po, pd = v["point only"], v["point + distance"]
        r = list(po["length_ratio"].values())
        rows.append((
            "Fig. 11: base-to-sphere vectors, nominal against identified",
            "under the point-only scale drift the vectors change but the axes still converge",
            f"point only: every vector scaled by {min(r):.4f}–{max(r):.4f} (a2 by "
            f"{po['a2_ratio']:.4f}), directions within {max(po['direction_change_deg'].values()):.3f} "
            f"deg, point rms {_um(po['point_rms_mm'])}; with pairs: "
            f"{min(pd['length_ratio'].values()):.4f}–{max(pd['length_ratio'].values()):.4f}",
            "agrees: one global scale, invisible to the point residuals",
            "[fig11_scale_drift.png](fig11_scale_drift.png)"))
    v = _load(f, "table2")
    if v:
        rows.append((
            "Table 2: the identified compensation values",
            "22 deviations of the real TX60",
            f"with Table 2 as the truth, every one of the {len(v['identified'])} is recovered "
            f"within {v['worst_error_in_std']:.1f} std (worst: {v['worst']}); verdict "
            f"'{v['verdict']}'",
            "agrees (a simulation: the paper's own values as the truth)",
            "[table2.md](table2.md)"))
    v = _load(f, "fig13_fig14_verify")
    if v:
        rows.append((
            "Figs. 13 and 14, headline: gauge moves and configuration scatter",
            "2.05 → 0.24 mm and 1.637 → 0.139 mm (real TX60)",
            f"{v['gauge_before_mm']:.3f} mm → {_um(v['gauge_after_mm'])} and "
            f"{v['scatter_before_mm']:.3f} mm → {_um(v['scatter_after_mm'])} (simulation, σ = 0.02 mm)",
            f"differs: before, Table 2 alone gives {100 * v['gauge_before_mm'] / 2.05:.0f}% and "
            f"{100 * v['scatter_before_mm'] / 1.637:.0f}% of the paper's errors; after, the "
            "simulation has no error source but the centring noise (see the error budget)",
            "[fig13_fig14_verify.png](fig13_fig14_verify.png)"))
    return rows


def _budget(f: Path) -> str:
    v = _load(f, "error_budget")
    if not v:
        return ""
    c = v["cells"]
    pm, ra, gb = c.get("paper-matching cell"), c.get("real-arm cell"), c.get("real arm + gauge bias")
    ve = c.get("real arm + verification by eye")
    dl = c.get("real arm + dial tip 70 mm")
    text = ["", "## Error budget (beyond the paper)", "",
            "[error_budget.md](error_budget.md), [error_budget.png](error_budget.png): one source at "
            "a time, then together (`studies/error_budget.py`, medians of "
            f"{v['draws_per_cell']} draws per cell).", ""]
    if ra and pm and gb:
        bias = sorted((float(k.split()[1]), k) for k in c if k.startswith("gauge_bias "))
        b2 = c[bias[-1][1]] if bias else {"gauge_after_mm": float("nan"),
                                          "scatter_after_mm": float("nan")}
        b2_level = bias[-1][0] if bias else float("nan")
        text.append(
            "Reading: centring noise, gauge tolerance, sphere form and stand-off error stay in the "
            "µm range after calibration; joint-level errors dominate. A 'real-arm cell' with "
            "magnitudes a TX60 plausibly has (gear transmission error 0.02 deg, about 1 arcmin; "
            "compliance 0.03 deg; warm-up 5e-5; the rest as specified) ends at "
            f"{ra['gauge_after_mm']:.3f} mm (gauge moves) and {ra['scatter_after_mm']:.3f} mm "
            "(scatter), against the paper's 0.24 and 0.139 mm: it explains the scatter, not the "
            "gauge moves. Joint errors raise both together; the paper's gauge error is 1.7 times "
            "its scatter. Only an error in the length reference, or in how the verification reads a "
            "distance, raises the gauge error alone. "
            + (f"The paper's own protocol does that: its dial gauge, 'fixed on the TX60 EE', "
               "touches the block and its stop, while the distance is computed from the recorded "
               "joints for the calibrated frame (the camera's). The jogs keep the controller's "
               "nominal orientation, so the real orientation turns between the two touches by the "
               "nominal model's orientation error, and the tip's lever turns that into a distance "
               "error that no calibration of the camera frame removes. With the tip 70 mm from the "
               f"camera frame the real arm gives {dl['gauge_after_mm']:.3f} and "
               f"{dl['scatter_after_mm']:.3f} mm, the paper's 0.24 and 0.139 mm; the lever alone "
               f"gives {c['dial_tip 50']['gauge_after_mm'] * 1e3:.0f} µm at 50 mm and raises the "
               f"before-calibration figure as well ({dl['gauge_before_mm']:.2f} against "
               f"{ra['gauge_before_mm']:.2f} mm). "
               if dl and "dial_tip 50" in c else "")
            + f"Two other distance-only errors fit as well: a {b2_level:g} mm systematic gauge bias "
            f"({b2['gauge_after_mm']:.3f} mm gauge, {b2['scatter_after_mm'] * 1e3:.1f} µm scatter; "
            f"with the real arm {gb['gauge_after_mm']:.3f} and {gb['scatter_after_mm']:.3f} mm), "
            "far more than any gauge block's tolerance but the size of a set-up offset in how the "
            "distance is realised; "
            + (f"and blocks set by eye 2.5 deg rms off the line of motion (13 mm over 300 mm; the "
               f"paper asks for 'as parallel as possible'): {ve['gauge_after_mm']:.3f} and "
               f"{ve['scatter_after_mm']:.3f} mm; at 1 deg the misalignment alone gives "
               f"{c['misalign 1']['gauge_after_mm'] * 1e3:.0f} µm. "
               if ve and "misalign 1" in c else "")
            + "Raising compliance alone instead "
            f"('paper-matching cell': {pm['gauge_after_mm']:.3f} and {pm['scatter_after_mm']:.3f} "
            "mm) takes 0.21 deg at 600 mm (about 2 mm of sag), more than a TX60 plausibly "
            "deflects. The paper's before-calibration error "
            f"(2.05 mm, against {c['none']['gauge_before_mm']:.2f} mm with Table 2 alone) also says "
            "that the real robot had errors the 22 deviations do not describe. In these cells "
            "symcal's verdict is 'poor fit' "
            f"({ra['calibrated']}, {gb['calibrated']} and {pm['calibrated']} of {ra['draws']} "
            "draws calibrated): the kinematic model does not explain such data, and symcal says so.")
    sl = c.get("slip 0.05")
    if sl:
        text.append("")
        text.append(
            "A camera-mount slip between the stand-offs is invisible to both of the paper's "
            "protocols (a constant tool offset cancels in a distance and in a scatter at fixed "
            f"orientation: {sl['gauge_after_mm'] * 1e3:.3f} µm), yet at 0.05 mm it leaves an "
            f"absolute error of {sl['calibration_error_mm']:.2f} mm: the paper's verification "
            "cannot see every error that matters.")
    return "\n".join(text) + "\n"


def _beyond(f: Path) -> str:
    out = []
    v = _load(f, "plan_gain")
    if v:
        p, r = v["plan"], v["random_100_same_candidates"]
        out.append(
            f"- **Pose planning** ([plan_gain.md](plan_gain.md)): 60 planned poses reach D_s "
            f"{p['ds']:.2f} against {r['ds']:.2f} for the median random 100; a random campaign "
            f"needs about {v['equivalent_random_poses']} poses to match. D-efficiency "
            f"{p['efficiency']:.3f} against the certified bound.")
    v = _load(f, "mukca_holdout")
    if v:
        sy, au, ss, sa = [], [], [], []
        for rob in v["results"].values():
            for s in rob["split"]:
                if "authors" not in s:  # no authors' URDF for this robot
                    continue
                sy.append(s["symcal"]["consistency_mm"])
                au.append(s["authors"]["consistency_mm"])
                ss.append(s["symcal"]["spacing_mm"])
                sa.append(s["authors"]["spacing_mm"])
        out.append(
            f"- **Real robots** ([mukca_holdout.md](mukca_holdout.md)): on held-out rows of the "
            f"public MUKCa Panda data, symcal's consistency RMS is {np.mean(sy):.3f} mm against "
            f"{np.mean(au):.3f} mm for the authors' calibrated URDFs, and its spacing error "
            f"{np.mean(ss):.3f} against {np.mean(sa):.3f} mm (70/30 splits, mean over the "
            "robots with an authors' URDF and over seeds).")
    v = _load(f, "mukca_prior")
    if v:
        (fc, fs), (ec, es) = v["loro_mean"]["fixed"], v["loro_mean"]["evidence"]
        out.append(
            f"- **The prior of an imported arm** ([mukca_prior.md](mukca_prior.md)): fitted on one "
            f"plate position and scored on the others, with one robot left out, a fixed prior "
            f"chosen on the other robots gives {fc:.4f} mm consistency and {fs:.3f} mm spacing "
            f"error (mean over the robots left out), the evidence (symcal's default, tuned on no "
            f"robot) {ec:.4f} and {es:.3f} mm.")
    v = _load(f, "nongeometric")
    if v:
        from nongeometric import summary

        s = summary(v["results"])
        a, b = s["split"].get("auto"), s["fit_on"].get("auto")
        if a:
            out.append(
                f"- **Beyond geometry** ([nongeometric.md](nongeometric.md)): joint-error terms "
                f"(harmonics of each joint angle, gravity compliance) chosen by the evidence "
                f"(`--nongeometric auto`) change the held-out consistency by "
                f"{100 * a['consistency_change_mean']:+.1f}% on average over the robots "
                f"(worst robot {100 * a['consistency_change_worst']:+.1f}%) and the spacing error "
                f"by {1000 * a['spacing_change_mean_mm']:+.1f} µm against the geometric fit "
                "(70/30 splits)" + (
                    f"; fitted on one position, by {100 * b['consistency_change_mean']:+.1f}% "
                    f"(worst {100 * b['consistency_change_worst']:+.1f}%) and "
                    f"{1000 * b['spacing_change_mean_mm']:+.1f} µm" if b else "") + ".")
    v = _load(f, "plan_real")
    if v:
        from plan_real import summary as plan_summary

        s = plan_summary(v["results"])
        out.append(
            f"- **Which recorded rows would have been enough** ([plan_real.md](plan_real.md)): "
            f"on the 70/30 splits of every MUKCa robot ({v['seeds']} seeds), `symcal plan "
            f"--choose-from` keeps K of the recorded rows; fitted on them, the held-out "
            f"consistency is at most the median random K-row subset's for every robot and "
            f"K <= 40: {'yes' if s['chosen_beats_random_every_robot_K_le_40'] else 'no'}. At "
            f"K = 30 a random subset needs {s['equivalent_rows_K30_mean']:.1f} rows on average "
            f"to match ({s['equivalent_ratio_K30_mean']:.2f} x 30).")
    return ("\n## Beyond the paper\n\n" + "\n".join(out) + "\n") if out else ""


def render(folder) -> str:
    f = Path(folder)
    head = ["# paper_figures", "",
            "Every figure and table of the paper symcal starts from, regenerated by "
            "`python studies/run_all.py` (`--quick` for a smoke run). Each study writes its "
            "figure and a JSON of the numbers; this file is rendered from those JSONs "
            "(`studies/paper_readme.py`), and a test checks that it matches them.", "",
            "| paper | what the paper shows | symcal | agree? | figure |",
            "|---|---|---|---|---|"]
    for name, paper, ours, agree, fig in _rows(f):
        head.append(f"| {name} | {paper} | {ours} | {agree} | {fig} |")
    return "\n".join(head) + "\n" + _budget(f) + _beyond(f) + _shading(f)


def _shading(f: Path) -> str:
    v = _load(f, "vision_shading")
    if not v:
        return ""
    from vision_shading import render_table

    return ("\n## Vision on shaded spheres\n\n"
            f"`studies/vision_shading.py`, {v['images']} images per lighting (shaded analytic "
            "renderer, 2048 x 1536 with distortion, stand-off 150-200 mm, up to 40% of the "
            "half-width off axis, noise 2 grey levels). The predicted std is each image's own "
            "(edge noise, and for the limb model the half rims' disagreement).\n\n"
            + render_table(v["rows"]) + "\n" + _closed_loop(f) + _pbr(f) + _camera_cell(f))


def _pbr(f: Path) -> str:
    v = _load(f, "vision_pbr")
    if not v:
        return ""
    from vision_shading import render_table

    return ("\n## Vision on physically based images\n\n"
            "`studies/vision_pbr.py` on `tests/data/pbr/` (Mitsuba 3 path tracing, a ceramic "
            "sphere: rough diffuse with a specular coat; the example camera, 1280 x 960 with "
            "distortion; stand-off 150-200 mm; sensor noise 2 grey levels). The self-luminous "
            "sphere is a flat disc: it checks the set's geometry.\n\n"
            + render_table(v["rows"]) + "\n")


def _camera_cell(f: Path) -> str:
    v = _load(f, "closed_loop_cell")
    if not v:
        return ""
    h, lp, ref = v["handeye"], v["loop"], v["reference"]
    rows = [("mount off the nominal tool", f"{v['mount_off_nominal']['translation_mm']:.2f} mm, "
             f"{v['mount_off_nominal']['rotation_deg']:.2f} deg"),
            ("hand-eye on the nominal arm", f"`{h['verdict']}`, {h['translation_error_mm']:.1f} mm"
             f" and {h['rotation_error_deg']:.1f} deg off"),
            ("hand-eye and solve rounds", ", ".join(f"{p['moved_std']:.1f}"
                                                    for p in v["passes"]) + " std moved"),
            ("loop", f"`{lp['verdict']}`, every parameter within {lp['max_abs_z']:.2f} std"),
            ("same images, true mount", f"`{ref['verdict']}`, within {ref['max_abs_z']:.2f} std")]
    rows += [(f"verification {k[:-3].replace('_', ' ')}",
              f"{_um(lp['verification'][k])} vs {_um(ref['verification'][k])} "
              f"(ratio {v['ratio'][k]:.2f})") for k in v["ratio"]]
    return ("\n## The camera cell from nothing\n\n`studies/closed_loop_cell.py` (seed "
            f"{v['seed']}): camera calibrate, camera handeye, locate, plan, the planned poses "
            "rendered on the true cell (Table 2 arm, every image with 0.02 mm repeatability), "
            "measure, solve, hand-eye on the calibrated arm and solve until the mount stops, "
            "verify; against the same images solved with the true mount "
            "(docs/howto/camera_cell.md).\n\n| step | figure |\n|---|---|\n"
            + "".join(f"| {a} | {b} |\n" for a, b in rows) + _camera_cells(f))


def _camera_cells(f: Path) -> str:
    rows = _load(f, "closed_loop_cells")
    if not rows:
        return ""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from closed_loop_cell import table

    return ("\nCells nobody tuned for (`python studies/closed_loop_cell.py --cells "
            f"{len(rows)}`: random mounts, sphere layouts, noise, the small or the study's "
            "camera; the ratios against the same images solved with the true mount):\n\n"
            + table(rows) + "\n")


def _closed_loop(f: Path) -> str:
    v = _load(f, "closed_loop_lighting")
    if not v:
        return ""
    lines = ["", "Closed loop (`studies/closed_loop_lighting.py`): a TX60 campaign simulated in the "
             "paper's setting (centring noise 0.02 mm), every row's image rendered under the "
             "lighting and measured; the images measured `ok` are solved with their own std.", "",
             "| lighting | images `ok` | rows solved | verdict | max \\|error\\|/std (parameter) "
             "| rms error/std | sigma factor |", "|---|---|---|---|---|---|---|"]
    for name, r in v.items():
        lines.append(f"| {name} | {r['ok']}/{r['images']} | {r['rows_solved']} | {r['verdict']} | "
                     f"{r['max_abs_error_over_std']:.2f} ({r['worst']}) | "
                     f"{r['rms_error_over_std']:.2f} | {r['sigma_posterior']:.2f} |")
    return "\n".join(lines) + "\n"
