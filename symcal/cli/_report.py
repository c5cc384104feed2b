"""What several commands print: the parameter table, the solve summary, the
verification figures, and the calibrated model written only for a calibration."""

from __future__ import annotations

from ..report.tables import ISO_ROWS, iso9283_rows
from ._common import _warn

def format_parameter_table(result, truth: dict | None = None) -> str:
    rows = [f"{'parameter':<10}{'nominal':>11}{'deviation':>12}{'std':>10}"
            + (f"{'true':>11}{'error/std':>11}" if truth else "") + "  unit  note"]
    for name, p in result.parameters.items():
        std = p["std"]
        line = (f"{name:<10}{p['nominal']:>11.4f}{p['deviation']:>+12.5f}"
                f"{(f'{std:.5f}' if std is not None else 'n/a'):>10}")
        if truth:
            t = truth.get(name, 0.0)
            z = (p["deviation"] - t) / std if std else float("nan")
            line += f"{t:>+11.5f}{z:>+11.2f}"
        line += f"  {p['unit']:<4}  {'AT BOUND' if p['at_bound'] else ''}"
        rows.append(line.rstrip())
    return "\n".join(rows)

#: How :func:`symcal.fit.groups.outlying_groups` found a group, in the summary's words.
_TEST_WORDS = {"scatter": " against the other groups, in scatter",
               "shift": ", a mean shift in recording order"}


def _summary(result) -> str:
    r, a, s = result.residuals, result.analysis, result.solver
    parts = [f"success: {result.success} ({result.status}), {s['iterations']} iterations, "
             f"solve {s['solve_time_s']:.3f} s (build {s['build_time_s']:.3f} s)"]
    rms = ", ".join(f"{k} {r[k + '_rms_mm']:.4f} mm" for k in ("point", "distance", "contact",
                                                                 "spacing", "tracker")
                    if r.get(k + "_rms_mm") is not None)
    if r.get("tracker_angle_rms_deg") is not None:
        rms += f", orientation {r['tracker_angle_rms_deg']:.4f} deg"
    parts.append(f"residual rms: {rms}; rows used {r['rows_used']}, rejected {r['rows_rejected']}"
                 + (f" (lines {', '.join(map(str, r['rejected_lines']))})" if r['rejected_lines'] else ""))
    for e in r.get("rejected_groups") or []:  # symcal.fit.groups
        parts.append(f"left out as a whole: {e['name']} ({', '.join(e['groups'])}; {e['rows']} "
                     f"rows, {e['rms_mm']:.3g} mm RMS, z {e['z']:.1f}"
                     f"{_TEST_WORDS.get(e.get('test'), '')})")
    if a["n_parameters"]:
        parts.append(f"rank {a['rank']} of {a['n_parameters']}, condition number "
                     f"{a['condition_number']:.3g}, posterior sigma factor "
                     f"{a['sigma_posterior']:.3f}")
    else:
        parts.append("every identified parameter is held by a bound: no rank or condition "
                     f"number to report; posterior sigma factor {a['sigma_posterior']:.3f}")
    prior = s.get("prior")
    if prior and prior.get("method") == "evidence":
        scales = ", ".join(f"{k.rsplit('_', 1)[0]} {v:.3g} {k.rsplit('_', 1)[1]}"
                           for k, v in prior["scale"].items())
        parts.append(f"prior sd: {scales}, chosen by the evidence (empirical Bayes) in "
                     f"{prior['iterations']} solves" + ("" if prior["converged"] else
                                                        " (not converged)") + _collapsed_text(prior))
    elif prior and prior.get("method") == "fixed":
        parts.append("prior sd: as declared in the model file (--prior fixed)")
    errors = s.get("errors")
    if errors and errors.get("model") != "independent":
        parts.append(f"contact errors correlated within a socket: white {errors['sigma_mm']:.3g} "
                     f"mm + process {errors['amplitude_mm']:.3g} mm over "
                     f"{errors['length_rad']:.2g} rad of joint angle, chosen by the evidence "
                     f"({errors['log_evidence'] - errors['log_evidence_independent']:+.1f} "
                     "against independent errors)")
    elif errors:
        parts.append(f"contact errors: independent ({errors['reason']})")
    sel = s.get("selection")
    if sel:
        parts.append(f"identified set: {sel['reason']}")
    ng = s.get("nongeometric")
    if ng and ng["mode"] != "none" and (ng["terms"] or ng["mode"] == "auto"):
        parts.append(f"joint-error terms: {len(ng['terms'])} ({ng['mode']}): {ng['reason']}")
    parts.append(f"verdict: {result.verdict}: {result.verdict_reason}")
    return "\n".join(parts)


def _collapsed_text(prior) -> str:
    """The widths the evidence collapsed and what was done (``solver.prior.collapsed``)."""
    out = []
    for g, c in (prior.get("collapsed") or {}).items():
        why = (f"its width at the floor ({c['scale']:.2g})" if c["at_floor"] else
               f"width {c['scale']:.3g}") + f", {c['determined']:.2g} parameters determined"
        out.append(f"{g} ({why}): " + (f"held at the model's own sd {c['start']:.3g}" if c["held"]
                                       else "switched off"))
    return ("; collapsed, " + "; ".join(out) + " (solver.prior.floor_rule)") if out else ""


def _write_calibrated(model, result, path, header: str, force: bool) -> bool:
    """Write the calibrated model only for the verdict ``calibrated``, or with --force."""
    from ..kinematics.model_toml import model_to_toml

    if path is None:
        return False
    if result.verdict == "not measured":  # nothing was measured: no model, even with --force
        _warn(f"verdict 'not measured': no calibrated model written to {path}")
        return False
    if not result.calibrated and not force:
        _warn(f"verdict {result.verdict!r}: no calibrated model written to {path} "
              "(--force writes it anyway)")
        return False
    if not result.calibrated:
        header = (f"FORCED: the verdict of this solve is {result.verdict!r}, not a calibration: "
                  f"{result.verdict_reason}\n" + header)
        _warn(f"--force: writing {path} although the verdict is {result.verdict!r}")
    model_to_toml(model.with_deviations(result.deviations(), name=f"{model.name} (calibrated)"),
                  path, header=header)
    return True


def format_verification(before: dict, after: dict) -> str:
    rows = [f"{'protocol':<34}{'before':>12}{'after':>12}"]
    for key, label in (("gauge", "gauge moves"), ("configuration", "configuration scatter")):
        for stat in ("mean_mm", "max_mm"):
            rows.append(f"{label + ' ' + stat.split('_')[0] + ' [mm]':<34}"
                        f"{before[key][stat]:>12.4f}{after[key][stat]:>12.4f}")
    rows.append(f"({after['gauge']['n']} gauge moves of 80-440 mm; "
                f"{after['configuration']['n_poses']} poses in every reachable branch)")
    iso = format_iso9283(before, after)
    return "\n".join(rows + ([iso] if iso else []))


def format_iso9283(before: dict, after: dict) -> str:
    rows = iso9283_rows(before, after)
    if not rows:
        return ""
    lines = ["ISO 9283 (mean and max over moves or poses of |figure|)"]
    lines += [f"{label + ' ' + stat + ' [mm]':<44}{b:>12.4f}{a:>12.4f}"
              for label, stat, b, a in rows]
    have = {r[0] for r in rows}
    why = {"RD": "repeats: --plan-moves with --cycles 2 or more",
           "RP": "repeats: --plan-moves with --cycles 2 or more",
           "AP": "readings in the robot's base frame: --measured with --base-frame"}
    for proto, key, label in ISO_ROWS:
        if label not in have and key in why:
            lines.append(f"{label.split(' (')[0]}: not available (needs {why[key]})")
    return "\n".join(lines)


def _verify(model, deviations: dict, truth_devs: dict, settings):
    from ..kinematics.chain import Chain
    from ..kinematics.numik import ik_for
    from ..use.verify import verify_parameters

    ik = ik_for(Chain(model))
    p_true = model.with_deviations(truth_devs).nominal_vector()
    before = verify_parameters(model, model.nominal_vector(), p_true, settings, ik)
    after = verify_parameters(model, model.with_deviations(deviations).nominal_vector(), p_true,
                              settings, ik)
    return before, after
