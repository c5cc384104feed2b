"""The report as one self-contained HTML page: inline CSS, figures as data-URI PNGs.

Nothing in the page refers to the network or to another file, so it opens from
a USB stick on an offline PC. The layout prints on A4 or Letter: each figure
is narrower than the page and never split across pages.
"""

from __future__ import annotations

import base64
import html

import numpy as np

from . import content, figures

__all__ = ["Inputs", "build_report", "write_report", "CSS"]

CSS = """
@page { size: auto; margin: 15mm; }
body { font: 10pt/1.4 "DejaVu Sans", Arial, sans-serif; color: #111; max-width: 180mm;
       margin: 0 auto; padding: 8mm 4mm; }
h1 { font-size: 16pt; margin: 0 0 2mm; } h2 { font-size: 12.5pt; margin: 7mm 0 2mm;
     border-bottom: 1px solid #888; break-after: avoid; }
table { border-collapse: collapse; margin: 2mm 0; font-size: 8.5pt; }
th, td { border: 1px solid #bbb; padding: 1px 5px; text-align: right; }
th { background: #eee; } td.l, th.l { text-align: left; }
tr { break-inside: avoid; }
figure { margin: 3mm 0; break-inside: avoid; page-break-inside: avoid; }
figure img { max-width: 100%; max-height: 200mm; display: block; }
figcaption { font-size: 8.5pt; color: #333; }
.verdict { border: 2px solid #111; padding: 2mm 4mm; break-inside: avoid; }
.verdict.bad { border-style: dashed; background: #f2f2f2; }
.big { font-size: 14pt; font-weight: bold; text-transform: uppercase; letter-spacing: 0.5pt; }
.mark { font-weight: bold; } code, pre { font-size: 8pt; white-space: pre-wrap;
        word-break: break-all; }
.note { color: #444; font-size: 8.5pt; }
"""


class Inputs:
    """What a report is built from (every field but `result` optional)."""

    def __init__(self, result, result_path, model=None, campaign=None, data_path=None,
                 model_path=None, verify=None, evaluate=(), plan=None, command=""):
        self.result, self.result_path = result, result_path
        self.model, self.campaign, self.data_path, self.model_path = (model, campaign,
                                                                       data_path, model_path)
        self.verify, self.evaluate, self.plan, self.command = verify, list(evaluate), plan, command


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _img(png: bytes, alt: str, caption: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return (f'<figure><img alt="{_e(alt)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>")


def _table(header, rows, left=1) -> str:
    """Header cells are escaped here; body cells are HTML already. The first `left`
    columns are left-aligned."""
    def cls(k):
        return ' class="l"' if k < left else ""
    th = "".join(f"<th{cls(k)}>{_e(h)}</th>" for k, h in enumerate(header))
    head = f"<thead><tr>{th}</tr></thead>" if any(header) else ""
    body = "".join("<tr>" + "".join(f"<td{cls(k)}>{v}</td>" for k, v in enumerate(r))
                   + "</tr>" for r in rows)
    return f"<table>{head}<tbody>{body}</tbody></table>"


def _num(v, fmt=".4f") -> str:
    return "n/a" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, fmt)


def _verdict(inp) -> str:
    r = inp.result
    a = r.analysis or {}
    cls = "verdict" if r.calibrated else "verdict bad"
    sig = a.get("sigma_posterior")
    return (f'<section class="{cls}" id="verdict"><div class="big">{_e(r.verdict)}</div>'
            f"<p>{_e(r.verdict_reason)}</p>"
            f"<p>Posterior sigma factor {_num(sig, '.3f')} (1 when the residuals are as large "
            f"as the sigmas say). IPOPT: {_e(r.status)}, success {_e(r.success)}.</p>"
            f"<p><b>Next:</b> {_e(content.next_step(r))}</p></section>")


def _data(inp) -> str:
    r, res, s = inp.result, inp.result.residuals or {}, inp.result.solver or {}
    out = ["<h2>Data</h2>"]
    rms = [(k, res.get(f"{k}_rms_mm")) for k in ("point", "distance", "contact", "spacing")]
    rows = [[_e(k), _num(v)] for k, v in rms if v is not None]
    out.append(f"<p>Campaign {_e(inp.data_path or r.campaign or '?')}: rows used {_e(res.get('rows_used', '?'))}, "
               f"rejected {_e(res.get('rows_rejected', 0))}.</p>")
    if s.get("sigma_contact_estimated"):
        out.append(f"<p>Contact sigma estimated from the data: "
                   f"{_num(s.get('sigma_contact_mm'))} mm (the scatter of a ball seated in a "
                   "socket, as these rows show it).</p>")
    out.append(_table(["kind", "residual RMS [mm]"], rows))
    whole = res.get("rejected_groups") or []
    if whole:  # groups wrong as a whole (symcal.fit.groups): named, and left out of the fit
        out.append("<p>Left out as wrong as a whole (moved, mislabelled or another tool: their "
                   "rows scatter far more than the other groups', or shift in the order they were "
                   "recorded):</p>")
        out.append(_table(["left out", "groups", "rows", "RMS [mm]", "z", "test"],
                          [[_e(e["name"]), _e(", ".join(e["groups"])), str(e["rows"]),
                            _num(e["rms_mm"]), f"{e['z']:.1f}", _e(e.get("test", "scatter"))]
                           for e in whole]))
    if inp.campaign is not None and inp.model is not None:
        groups, label = content.residual_groups(inp.model, r, inp.campaign)
        if groups:
            counts = [[_e(g), str(len(u) + len(b)), str(len(b)),
                       _num(float(np.sqrt(np.mean(u ** 2))) if len(u) else None)]
                      for g, u, b in groups]
            out.append(_table(["group", "rows", "rejected", "RMS |r| of used rows [mm]"],
                              counts))
            out.append(_img(figures.residual_figure(groups, label), "residuals per group",
                            "Residual of every row the fit used, at the calibrated model (not "
                            "held out: see Accuracy for rows the fit never saw), per sphere or "
                            "socket; rejected rows as crosses."))
    rej = content.rejected_lines(r, inp.data_path)
    if rej:
        out.append("<p>Rejected rows (line of the data file, and its text):</p>")
        out.append(_table(["line", "text"], [[str(n), f"<code>{_e(t)}</code>"] for n, t in rej],
                          left=2))
    elif not (res.get("rows_rejected") or 0):
        out.append('<p class="note">No row was rejected.</p>')
    return "\n".join(out)


def _parameters(inp) -> str:
    r = inp.result
    rows = []
    for n, p in r.parameters.items():
        at = p.get("at_bound")
        rows.append([_e(n), _num(p.get("nominal")), _num(p.get("deviation"), "+.5f"),
                     _num(p.get("std"), ".5f"),
                     f"{_num(p.get('lower'), 'g')} .. {_num(p.get('upper'), 'g')}",
                     _e(p.get("unit", "")), '<span class="mark">AT BOUND</span>' if at else ""])
    out = ["<h2>Parameters</h2>",
           _table(["parameter", "nominal", "deviation", "std", "bounds", "unit", "note"], rows,
                  left=1)]
    prior = (r.solver or {}).get("prior")
    if prior and prior.get("method") == "evidence":
        scales = ", ".join(f"{k.rsplit('_', 1)[0]} {v:.3g} {k.rsplit('_', 1)[1]}"
                           for k, v in prior["scale"].items())
        out.append(f"<p>Prior sd of the deviations: {_e(scales)}, chosen by the evidence "
                   f"(empirical Bayes, {_e(prior.get('iterations'))} solves): "
                   f"{_e(prior.get('reason', ''))}.</p>")
    elif prior and prior.get("method") == "fixed":
        out.append("<p>Prior sd of the deviations: as declared in the model file.</p>")
    ng = (r.solver or {}).get("nongeometric")
    if ng and ng.get("terms"):
        out.append(f"<p>Joint-error terms ({len(ng['terms'])}, {_e(ng['mode'])}): "
                   f"{_e(ng.get('reason', ''))}.</p>")
    if any(p.get("at_bound") for p in r.parameters.values()):
        out.append('<p class="note">AT BOUND: the bound holds this parameter, not the data; '
                   "its value is the bound's, not a measurement.</p>")
    out.append(_img(figures.parameter_figure(r.parameters), "identified deviations",
                    "Identified deviations from the nominal model with ±2 std."))
    corr = content.correlations(r)
    if corr is not None:
        out.append(_img(figures.correlation_figure(corr), "correlation heat map",
                        "Correlation of the identified parameters (from the covariance)."))
        if corr["pairs"]:
            words = [f"{_e(a)} and {_e(b)} (rho {rho:+.3f}): the data tell them apart poorly; "
                     f"{'they move together' if rho > 0 else 'one makes up for the other'}"
                     for a, b, rho in corr["pairs"][:12]]
            out.append("<p>Strongly correlated pairs:</p><ul>" +
                       "".join(f"<li>{w}</li>" for w in words) + "</ul>")
        else:
            out.append(f'<p class="note">No pair correlated beyond |rho| = '
                       f"{content.CORRELATED}.</p>")
    return "\n".join(out)


def _identifiability(inp) -> str:
    a, model = inp.result.analysis or {}, inp.model
    out = ["<h2>Identifiability</h2>",
           f"<p>Rank {_e(a.get('rank', '?'))} of {_e(a.get('n_parameters', '?'))}, condition "
           f"number {_num(a.get('condition_number'), '.3g')} (of the scaled Jacobian, the free "
           "sphere or socket centres eliminated).</p>"]
    dirs = a.get("unidentifiable") or []
    if not dirs:
        out.append('<p class="note">Every identified parameter is identifiable from these '
                   "data.</p>")
    for d in dirs:
        top = sorted(d["direction"].items(), key=lambda kv: -abs(kv[1]))[:4]
        words = ", ".join(f"{_e(k)} {v:+.2f}" for k, v in top)
        text = ""
        if model is not None:
            from ..analysis.identifiability import describe_direction
            text = describe_direction(d["direction"], model, d.get("not_seen", False))
        out.append(f"<p>Unidentifiable direction: {words}. {_e(text)}</p>")
    return "\n".join(out)


def _accuracy(inp) -> str:
    out = ["<h2>Accuracy</h2>"]
    if inp.model is not None:
        w = content.workspace_std(inp.model, inp.result)
        if w is None:
            out.append('<p class="note">No predicted accuracy: the result has no finite '
                       "covariance (a parameter is unidentifiable or held by a bound).</p>")
        else:
            out.append(f"<p>Predicted std of the calibrated tool position, from the covariance, "
                       f"over {w['n']} random configurations in the joint limits: median "
                       f"{_num(w['median'])} mm, 95th percentile {_num(w['p95'])} mm, largest "
                       f"{_num(w['max'])} mm.</p>")
            out.append(_img(figures.accuracy_figure(w["xyz"], w["std"]), "predicted accuracy",
                            "What the parameters' uncertainty leaves in the tool position "
                            "(it does not include the measurement noise of a new row)."))
    else:
        out.append('<p class="note">Give --model for the predicted accuracy over the '
                   "workspace.</p>")
    for label, ev in inp.evaluate:
        what = ("In-sample evaluation, not held-out (its rows are rows this result was solved "
                "on)" if ev.get("held_out") is False else "Held-out evaluation")
        figures_ = (f"position error RMS {_num(ev.get('rms_mm'))} mm (tracker rows)"
                    if "consistency_rms_mm" not in ev else
                    f"consistency {_num(ev.get('consistency_rms_mm'))} mm, mean spacing error "
                    f"{_num(ev.get('spacing_mean_mm'))} mm")
        out.append(f"<p>{what} ({_e(label)}, {_e(ev.get('rows', '?'))} rows): {figures_}.</p>")
    if inp.verify is not None:
        out.append(_verification(inp.verify))
    return "\n".join(out)


def _verification(v) -> str:
    from .tables import verification_rows

    out = ["<p>Verification, nominal (before) against calibrated (after):</p>",
           _table(["figure", "before [mm]", "after [mm]"], verification_rows(v["before"],
                                                                           v["after"]))]
    out.append(_img(figures.verify_figure(v["before"], v["after"]), "verification",
                    "The paper's protocols: gauge-move distance errors, and one pose reached in "
                    "every IK branch."))
    return "\n".join(out)


def _provenance(inp) -> str:
    from .. import __version__

    r, prov = inp.result, inp.result.provenance or {}
    s = r.solver or {}
    rows = [["symcal (this report)", _e(__version__)],
            ["report command", f"<code>{_e(inp.command)}</code>"],
            ["result", _e(inp.result_path)],
            ["solve command", f"<code>{_e(prov.get('command', 'not recorded'))}</code>"],
            ["solved with symcal", _e(prov.get("symcal", "not recorded"))],
            ["solved on (UTC)", _e(prov.get("date_utc", "not recorded"))],
            ["solver", _e(f"IPOPT {r.status}, {s.get('iterations', '?')} iterations, "
                          f"{s.get('rounds', '?')} round(s), solve {_num(s.get('solve_time_s'), '.3f')} s")]]
    for role, f in (prov.get("files") or {}).items():
        rows.append([f"{_e(role)} at the solve", f"{_e(f.get('path'))}<br><code>"
                     f"{_e(f.get('sha256') or 'built in')}</code>"])
    for role, path, rec, now, same in content.file_checks(r, {"model": inp.model_path,
                                                              "data": inp.data_path}):
        state = {True: "same file as at the solve", False: "<b>CHANGED since the solve</b>",
                 None: "no hash recorded at the solve"}[same]
        rows.append([f"{_e(role)} given now", f"{_e(path)}<br><code>{_e(now)}</code> ({state})"])
    return "<h2>Provenance</h2>" + _table(["", ""], rows, left=2)


def build_report(inp: Inputs) -> str:
    """The whole page, as a string."""
    r = inp.result
    model_name = inp.model.name if inp.model is not None else (r.model or "?")
    title = f"{r.verdict}: symcal calibration report, {model_name}"
    parts = [_verdict(inp), _data(inp), _parameters(inp), _identifiability(inp), _accuracy(inp)]
    if inp.plan is not None:
        from .tables import plan_section
        parts.append(plan_section(inp.plan))
    parts.append(_provenance(inp))
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_e(title)}</title><style>{CSS}</style></head><body>"
            f"<h1>{_e(title)}</h1>" + "\n".join(parts) + "</body></html>\n")


def write_report(inp: Inputs, path) -> int:
    """Build the page and write it atomically to `path`; returns its size in bytes."""
    from .._io import atomic_write

    page = build_report(inp)
    with atomic_write(path) as fh:
        fh.write(page)
    return len(page.encode())
