"""Error budget (beyond the paper): which error sources of a real cell explain 0.24 mm and 0.139 mm?

The paper's TX60 reached a mean gauge-move error of 0.24 mm and a
configuration scatter of 0.139 mm after calibration; symcal's simulation with
centring noise alone reaches a few µm. Here the paper's setting (4 spheres x
50 poses at 150/200 mm, 10 gauge pairs, the true robot deviating by Table 2)
is measured with one error source at a time, then with several together, and
calibrated with symcal's default solve. For every draw:

- calibration error: mean distance, over 200 random configurations, between
  where the calibrated model puts the tool and where the cell at
  verification time really puts it (every source included) [mm];
- gauge-move error: the paper's Fig. 13 protocol (50 moves, 80-440 mm) on
  the true cell, joint errors included [mm];
- configuration scatter: the paper's Fig. 14 protocol (10 tool poses, every
  branch) on the true cell [mm].

Sources (``--sources`` levels are in the table SOURCES):
- ``centring``: camera centring noise on x, y [mm]; ``z``: on the stand-off [mm];
- ``encoder``: joint encoder noise [deg], in calibration and verification;
- ``backlash``: each joint at +-b [deg] at random, both phases (TX60
  repeatability +-0.02 mm is about 0.002 deg at 600 mm);
- ``compliance``: gravity deflection of joints 2 and 3 in proportion to the
  gravity torque of a load at the flange, c [deg] at 600 mm horizontal lever;
- ``thermal``: all lengths grow by this fraction between calibration and
  verification;
- ``gauge``: gauge-block length error, sigma [mm] (grade and seating);
- ``gauge_bias``: every gauge distance systematically this much longer than
  its nominal length [mm] (a length reference with a set-up offset);
- ``form``: sphere form error, a random apparent-centre shift per view [mm];
- ``slip``: the camera mount shifts by this much [mm] (and 1/100 of it in
  rad) when the focus changes to the second stand-off;
- ``misalign``: verification only: each gauge block of the Fig. 13 protocol
  is set off the robot's line of motion by a random angle of this rms [deg],
  and the dial gauge reads the move's component along the block;
- ``dial_tip``: verification only, the paper's touch protocol. The controller
  jogs on its nominal model (the same motion before and after calibration);
  the tip of the dial gauge, this many mm along the tool axis from the
  calibrated tool (camera) frame, touches the block and its stop, so the
  block length is what the tip moved; the distance is computed from the
  recorded joints for the tool frame. The real orientation turns between the
  touches by the nominal model's orientation error, and the lever turns that
  into a distance error that no calibration of the tool frame removes;
- ``transmission``: gear transmission error of every joint,
  A (sin(q + phi1) + 0.5 sin(2q + phi2)) [deg], phases fixed per cell
  (1 arcmin = 0.017 deg is a typical gearbox figure).

Draws run through :mod:`symcal.sim.montecarlo` (``--jobs``, ``--resume``).
Writes ``error_budget.{json,md,png}`` into ``--out``.

    python studies/error_budget.py [--draws 12] [--jobs 2] [--quick] [--out paper_figures]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from _common import parse, pyplot

#: source -> levels tried one at a time
SOURCES = {
    "centring": (0.01, 0.02, 0.05, 0.1),
    "z": (0.05, 0.2, 1.0),
    "encoder": (0.001, 0.003, 0.01),
    "backlash": (0.002, 0.005, 0.01),
    "compliance": (0.005, 0.02, 0.05),
    "thermal": (2e-5, 1e-4, 3e-4),
    "gauge": (0.002, 0.01, 0.05),
    "form": (0.001, 0.005, 0.02),
    "slip": (0.01, 0.05, 0.2),
    "transmission": (0.005, 0.01, 0.02),
    "gauge_bias": (0.02, 0.05, 0.2),
    "misalign": (0.5, 1.0, 2.5),
    "dial_tip": (25.0, 50.0, 100.0),
}
UNITS = {"centring": "mm", "z": "mm", "encoder": "deg", "backlash": "deg", "compliance": "deg",
         "thermal": "1", "gauge": "mm", "form": "mm", "slip": "mm", "transmission": "deg",
         "gauge_bias": "mm", "misalign": "deg", "dial_tip": "mm"}
#: a good TX60 cell (geometry and repeatability as specified), and one with the gear
#: transmission error, compliance and warm-up of a real arm
COMBINED = {
    "good cell": {"centring": 0.02, "z": 0.2, "encoder": 0.001, "backlash": 0.002,
                  "compliance": 0.005, "thermal": 2e-5, "gauge": 0.002, "form": 0.001,
                  "slip": 0.01},
    "real-arm cell": {"centring": 0.02, "z": 0.2, "encoder": 0.001, "backlash": 0.002,
                      "compliance": 0.03, "thermal": 5e-5, "gauge": 0.002, "form": 0.001,
                      "slip": 0.01, "transmission": 0.02},
    # what it takes to reproduce the paper's 0.24 / 0.139 mm with these sources
    "paper-matching cell": {"centring": 0.02, "z": 0.2, "encoder": 0.001, "backlash": 0.002,
                            "compliance": 0.21, "thermal": 5e-5, "gauge": 0.002, "form": 0.001,
                            "slip": 0.01, "transmission": 0.022},
    # or the real arm, verified along gauge blocks set by eye (2.5 deg rms off the motion)
    "real arm + verification by eye": {"centring": 0.02, "z": 0.2, "encoder": 0.001,
                                       "backlash": 0.002, "compliance": 0.03, "thermal": 5e-5,
                                       "gauge": 0.002, "form": 0.001, "slip": 0.01,
                                       "transmission": 0.02, "misalign": 2.5},
    # or the real arm verified as the paper describes it: the dial-gauge tip 70 mm
    # from the camera frame whose distances are computed
    "real arm + dial tip 70 mm": {"centring": 0.02, "z": 0.2, "encoder": 0.001,
                                  "backlash": 0.002, "compliance": 0.03, "thermal": 5e-5,
                                  "gauge": 0.002, "form": 0.001, "slip": 0.01,
                                  "transmission": 0.02, "dial_tip": 70.0},
    # the real arm again, calibrated with joint-error terms (symcal solve --nongeometric
    # compliance+h2): harmonics of order 2 and the compliance proxy on every joint
    "real-arm cell, fit compliance+h2": {"centring": 0.02, "z": 0.2, "encoder": 0.001,
                                         "backlash": 0.002, "compliance": 0.03,
                                         "thermal": 5e-5, "gauge": 0.002, "form": 0.001,
                                         "slip": 0.01, "transmission": 0.02,
                                         "fit": "compliance+h2"},
    "paper-matching cell, fit compliance+h2": {"centring": 0.02, "z": 0.2, "encoder": 0.001,
                                               "backlash": 0.002, "compliance": 0.21,
                                               "thermal": 5e-5, "gauge": 0.002, "form": 0.001,
                                               "slip": 0.01, "transmission": 0.022,
                                               "fit": "compliance+h2"},
    # or the real arm plus a length reference that is systematically 0.2 mm long
    "real arm + gauge bias": {"centring": 0.02, "z": 0.2, "encoder": 0.001, "backlash": 0.002,
                              "compliance": 0.03, "thermal": 5e-5, "gauge": 0.002, "form": 0.001,
                              "slip": 0.01, "transmission": 0.02, "gauge_bias": 0.2},
}
PAPER = {"gauge_after_mm": 0.24, "scatter_after_mm": 0.139, "gauge_before_mm": 2.05,
         "scatter_before_mm": 1.637}


class BudgetStudy:
    """One cell (a dict of source levels): measure, calibrate, verify. See the module text."""

    def __init__(self, sources: dict, seed: int = 0):
        self.sources, self.seed = dict(sources), int(seed)
        #: the joint-error terms the calibration fits (``--nongeometric``), none by default
        self.fit = self.sources.pop("fit", None)

    def describe(self):
        return {"sources": self.sources, "seed": self.seed, "fit": self.fit}

    def setup(self):
        from symcal.kinematics.chain import Chain
        from symcal.fit.identify import Identification
        from symcal.kinematics.model_toml import load_model
        from symcal.sim.simulate import SimulationSettings, simulate_campaign
        from symcal.sim.truth import paper_deviations
        from symcal.use.verify import VerifySettings

        model = load_model("tx60")
        devs = paper_deviations()
        clean, truth = simulate_campaign(model, devs, SimulationSettings(sigma=0, sigma_z=0,
                                                                         seed=self.seed))
        p_true = truth.parameters(model)
        chain = Chain(model)
        T = chain.tool_pose(clean.q, p_true)
        P = np.einsum("nij,nj->ni", T[:, :3, :3], clean.xyz) + T[:, :3, 3]
        rng = np.random.default_rng(99)
        q_map = rng.uniform(model.limits[:, 0], model.limits[:, 1], (200, 6))
        fit = model
        if self.fit:  # the calibrated model carries joint-error terms
            from symcal.analysis.nongeometric import parse_mode, with_terms
            from symcal.analysis.selection import select_terms

            fit, _ = select_terms(with_terms(model, parse_mode(self.fit)), clean)
        return {"model": model, "chain": chain, "clean": clean, "P": P, "p_true": p_true,
                "fit": fit, "fit_chain": Chain(fit),
                "ident": Identification(fit, clean), "vs": VerifySettings(), "q_map": q_map,
                "standoff": np.round(np.linalg.norm(clean.xyz, axis=1))}

    # -- the cell's error sources -------------------------------------------------------
    def joint_error(self, state, q, rng):
        """Joint-angle error [deg] of the real cell at commanded q (n, 6)."""
        s = self.sources
        dq = np.zeros_like(q)
        if s.get("transmission"):  # gear error: once and twice per joint turn, fixed phases
            ph = self._phases
            qr = np.radians(q)
            dq += s["transmission"] * (np.sin(qr + ph[0]) + 0.5 * np.sin(2 * qr + ph[1]))
        if s.get("encoder"):
            dq += rng.normal(0, s["encoder"], q.shape)
        if s.get("backlash"):
            dq += s["backlash"] * rng.choice([-1.0, 1.0], q.shape)
        if s.get("compliance"):
            dq[:, 1:3] += s["compliance"] * _gravity_levers(state, q) / 600.0
        return dq

    def draw(self, state, k, rng):
        from symcal.use.verify import (configuration_statistics, gauge_statistics, plan_configurations,
                                   plan_gauge_moves)

        s, model, chain = self.sources, state["model"], state["chain"]
        c = state["clean"]
        self._phases = rng.uniform(0, 2 * np.pi, (2, 6))  # this cell's gears
        P = state["P"].copy()
        p_true = state["p_true"].copy()
        if s.get("gauge") or s.get("gauge_bias"):
            for i, j in c.distance_pairs:
                u = (P[j] - P[i]) / np.linalg.norm(P[j] - P[i])
                P[j] += (rng.normal(0, s.get("gauge", 0.0)) + s.get("gauge_bias", 0.0)) * u
        if s.get("form"):
            P += rng.normal(0, s["form"], P.shape)
        q_true = c.q + self.joint_error(state, c.q, rng)
        T = chain.tool_pose(q_true, p_true)
        if s.get("slip"):
            far = state["standoff"] > state["standoff"].min()
            D = _slip(rng, s["slip"])
            T[far] = T[far] @ D
        xyz = np.einsum("nji,nj->ni", T[:, :3, :3], P - T[:, :3, 3])
        xyz[:, :2] += rng.normal(0, s.get("centring", 0.0), (len(xyz), 2))
        xyz[:, 2] += rng.normal(0, s.get("z", 0.0), len(xyz))
        r = state["ident"].solve(xyz=xyz)
        # the model under test: geometric, or with the fitted joint-error terms
        fit, fit_chain = state["fit"], state["fit_chain"]
        p_cal = fit.with_deviations(r.deviations()).nominal_vector()
        # the cell at verification time: thermal growth, the slipped mount
        p_ver = p_true.copy()
        if s.get("thermal"):
            for i in range(len(p_ver)):
                if model.parameter_names[i][0] in "ad":
                    p_ver[i] *= 1 + s["thermal"]
        tool_fix = D if s.get("slip") else np.eye(4)
        out = {"verdict": r.verdict, "sigma_factor": r.analysis.get("sigma_posterior")}

        def real(q, tip=np.array([0.0, 0.0, 0.0, 1.0])):
            """Where a point of the tool (homogeneous, tool frame) really is at commanded q."""
            return (chain.tool_pose(q + self.joint_error(state, q, rng), p_ver) @ tool_fix
                    @ tip)[:, :3]

        if s.get("dial_tip"):
            # The paper's touch protocol: the controller jogs on its nominal model (the
            # same motion before and after), the dial-gauge tip `dial_tip` mm along the
            # tool axis touches the block and its stop, so the block length is what the
            # tip really moved; the distance is computed from the recorded joints with
            # the model under test, for the tool frame.
            jog = plan_gauge_moves(fit, fit.nominal_vector(), state["vs"])
            tip = np.array([0.0, 0.0, s["dial_tip"], 1.0])
        for label, p_cmd in (("before", fit.nominal_vector()), ("after", p_cal)):
            if s.get("dial_tip"):
                mv = jog
                reference = np.linalg.norm(real(mv["qa"], tip) - real(mv["qb"], tip), axis=1)
                moved = np.linalg.norm(fit_chain.tool_pose(mv["qa"], p_cmd)[:, :3, 3]
                                       - fit_chain.tool_pose(mv["qb"], p_cmd)[:, :3, 3], axis=1)
            else:
                # moves commanded on the model under test; the dial reads the real move
                mv = plan_gauge_moves(fit, p_cmd, state["vs"])
                moved = np.linalg.norm(real(mv["qa"]) - real(mv["qb"]), axis=1)
                reference = mv["lengths_mm"]
            if s.get("misalign"):  # the dial gauge reads the move along a misaligned block
                phi = np.radians(rng.normal(0, s["misalign"], len(moved)))
                moved = moved * np.cos(phi)
            out[f"gauge_{label}_mm"] = gauge_statistics(moved, reference)["mean_mm"]
            poses = plan_configurations(fit, p_cmd, state["vs"])
            out[f"scatter_{label}_mm"] = configuration_statistics(
                [real(p["q"]) for p in poses])["mean_mm"]
        # what the calibrated model predicts against where the cell really goes
        qm = state["q_map"]
        out["calibration_error_mm"] = float(np.mean(np.linalg.norm(
            fit_chain.tool_pose(qm, p_cal)[:, :3, 3] - real(qm), axis=1)))
        return out


def _slip(rng, size):
    """A rigid shift of `size` mm in a random direction, rotated size/100 rad about another."""
    from symcal.kinematics.frames import rotation_from_rpy

    D = np.eye(4)
    if size:
        u = rng.normal(size=3)
        D[:3, 3] = size * u / np.linalg.norm(u)
        w = rng.normal(size=3)
        D[:3, :3] = rotation_from_rpy(0.01 * size * w / np.linalg.norm(w))
    return D


def _gravity_levers(state, q):
    """Signed horizontal lever [mm] of the flange about the axes of joints 2 and 3, (n, 2).

    The gravity torque of a load at the flange about joint j is proportional to
    z_j . ((p_flange - o_j) x (-e_z)); the deflection follows the torque.
    """
    from symcal.kinematics.reference import link_transforms

    model = state["model"]
    p = state["chain"].internal(state["p_true"])
    qr = np.radians(q)
    n = len(q)
    T = np.broadcast_to(model.base, (n, 4, 4)).copy()
    frames = [T]
    for i in range(6):
        T = T @ link_transforms(qr[:, i], *p[5 * i:5 * i + 5])
        frames.append(T)
    pf = frames[-1][:, :3, 3]
    out = np.zeros((n, 2))
    for col, j in enumerate((1, 2)):  # joints 2 and 3 rotate about z of frames[j]
        o, z = frames[j][:, :3, 3], frames[j][:, :3, 2]
        torque = np.einsum("ni,ni->n", z, np.cross(pf - o, np.array([0.0, 0.0, -1.0])))
        out[:, col] = torque
    return out


def _summary(draws):
    keys = ("gauge_before_mm", "gauge_after_mm", "scatter_before_mm", "scatter_after_mm",
            "calibration_error_mm")
    ok = [d for d in draws if d["verdict"] == "calibrated"]
    res = {k: float(np.median([d[k] for d in draws])) for k in keys}
    res["calibrated"] = len(ok)
    res["draws"] = len(draws)
    sf = [d["sigma_factor"] for d in draws if d["sigma_factor"] is not None]
    res["sigma_factor"] = float(np.median(sf)) if sf else None
    return res


def main(argv=None):
    args = parse(__doc__, argv, draws=(int, 12, "draws per cell"),
                 jobs=(int, 2, "worker processes"),
                 quick=(bool, False, "one level per source and 2 draws (a smoke run)"),
                 resume=(bool, False, "continue the draws in the results files"),
                 scheduler=(str, None, "tcp://HOST:PORT of a dask.distributed scheduler"))
    from symcal.sim.montecarlo import run

    t0 = time.perf_counter()
    out_dir = Path(args.out)
    runs = out_dir / ".runs"
    draws = 2 if args.quick else args.draws
    cells = {"none": {}}
    for name, levels in SOURCES.items():
        for lv in (levels[1:2] if args.quick else levels):
            cells[f"{name} {lv:g}"] = {name: lv}
    cells.update(COMBINED)
    table = {}
    for label, src in cells.items():
        path = runs / f"error_budget.{label.replace(' ', '_')}.jsonl"
        if path.exists() and not args.resume:
            path.unlink()
        res = run(BudgetStudy(src, args.seed), draws, seed=args.seed + 1, results=path,
                  resume=args.resume, n_jobs=args.jobs, scheduler=args.scheduler, desc=label)
        table[label] = {"sources": {k: v for k, v in src.items() if k != "fit"},
                        "fit": src.get("fit"), **_summary(res)}
        t = table[label]
        print(f"{label:>24}: gauge {t['gauge_before_mm']:.3f} -> {t['gauge_after_mm']:.4f} mm, "
              f"scatter {t['scatter_before_mm']:.3f} -> {t['scatter_after_mm']:.4f} mm, "
              f"calibration error {t['calibration_error_mm']:.4f} mm ({t['calibrated']}/"
              f"{t['draws']} calibrated)", flush=True)
    data = {"paper": PAPER, "cells": table, "units": UNITS, "draws_per_cell": draws,
            "seed": args.seed, "runtime_s": time.perf_counter() - t0}
    (out_dir / "error_budget.json").write_text(json.dumps(data, indent=1) + "\n")
    (out_dir / "error_budget.md").write_text(_markdown(data))
    _figure(data, out_dir / "error_budget.png")


def _markdown(d) -> str:
    rows = ["| cell | gauge move before → after [mm] | scatter before → after [mm] | "
            "calibration error [mm] | calibrated |", "|---|---|---|---|---|"]
    for label, t in d["cells"].items():
        rows.append(f"| {label} | {t['gauge_before_mm']:.3f} → {t['gauge_after_mm']:.4f} | "
                    f"{t['scatter_before_mm']:.3f} → {t['scatter_after_mm']:.4f} | "
                    f"{t['calibration_error_mm']:.4f} | {t['calibrated']}/{t['draws']} |")
    p = d["paper"]
    rows.append(f"| **the paper's TX60** | {p['gauge_before_mm']} → {p['gauge_after_mm']} | "
                f"{p['scatter_before_mm']} → {p['scatter_after_mm']} | | |")
    return ("Medians over " + str(d["draws_per_cell"]) + " draws per cell; levels in "
            "mm, deg or a length fraction (thermal).\n\n" + "\n".join(rows) + "\n")


def _figure(d, path):
    plt = pyplot()
    cells = [k for k in d["cells"] if k != "none"]
    g = [d["cells"][k]["gauge_after_mm"] * 1e3 for k in cells]
    sc = [d["cells"][k]["scatter_after_mm"] * 1e3 for k in cells]
    y = np.arange(len(cells))
    fig, ax = plt.subplots(figsize=(10, 0.32 * len(cells) + 1.6))
    ax.barh(y - 0.2, g, 0.4, color="C0", label="gauge-move error after calibration")
    ax.barh(y + 0.2, sc, 0.4, color="C1", label="configuration scatter after calibration")
    ax.axvline(d["paper"]["gauge_after_mm"] * 1e3, color="C0", ls="--", lw=1,
               label="paper: 240 µm gauge")
    ax.axvline(d["paper"]["scatter_after_mm"] * 1e3, color="C1", ls="--", lw=1,
               label="paper: 139 µm scatter")
    ax.set_xscale("log")
    ax.set_xlim(0.1, 2000)  # below 0.1 µm (the slip cells: absorbed) the bars sit at the edge
    ax.set_yticks(y, [f"{k} ({d['units'].get(k.split()[0], '')})" if k.split()[0] in d["units"]
                      else k for k in cells], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("median after calibration [µm], log scale (bars at the left edge: < 0.1 µm)")
    ax.set_title("TX60 error budget: one source at a time, then together", fontsize=10, pad=40)
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, frameon=False)
    ax.grid(True, axis="x", which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
