"""Tables of the report that come from companion files: verification and pose plan."""

from __future__ import annotations

import html

__all__ = ["verification_rows", "plan_section"]


def _f(v) -> str:
    return "n/a" if v is None else f"{v:.4f}"


def verification_rows(before: dict, after: dict) -> list:
    """Rows ``[figure, before, after]`` [mm]: the paper's protocols, then ISO 9283's names."""
    rows = []
    for key, label in (("gauge", "gauge moves |error|"), ("configuration",
                                                          "configuration scatter")):
        if key in before and key in after:
            for stat in ("mean_mm", "max_mm"):
                rows.append([f"{label}, {stat.split('_')[0]}", _f(before[key][stat]),
                             _f(after[key][stat])])
    for label, stat, b, a in iso9283_rows(before, after):
        rows.append([f"ISO 9283 {label}, {stat} of |figure|", _f(b), _f(a)])
    return [[html.escape(r[0]), r[1], r[2]] for r in rows]


def iso9283_rows(before: dict, after: dict) -> list:
    """``[(label, statistic, before, after)]`` of the ISO 9283 figures both sides have [mm]."""
    out = []
    for proto, key, label in ISO_ROWS:
        b = before.get(proto, {}).get("iso9283", {}).get(key)
        a = after.get(proto, {}).get("iso9283", {}).get(key)
        if not b or not a or b["mean"] is None or a["mean"] is None:
            continue
        for stat in ("mean", "max"):
            out.append((label, stat, b[stat], a[stat]))
    return out


#: ISO 9283 figures: (protocol, key, label with the clause)
ISO_ROWS = (("gauge", "AD", "distance accuracy AD (7.5.1)"),
            ("gauge", "RD", "distance repeatability RD (7.5.2)"),
            ("configuration", "AP", "pose accuracy AP (7.2.1)"),
            ("configuration", "RP", "pose repeatability RP (7.2.2)"),
            ("configuration", "vAP", "multi-directional vAP (7.2.3)"))


def plan_section(plan: dict) -> str:
    """A short section on a pose plan (``symcal plan --report``)."""
    e = html.escape
    rows = [("criterion", plan.get("criterion")), ("poses", plan.get("poses")),
            ("gauge pairs", plan.get("pairs")),
            ("value of the plan", plan.get("value")),
            ("certified bound", plan.get("bound")),
            ("efficiency (value / bound)", plan.get("efficiency")),
            ("random poses carrying the same information", plan.get("random_equivalent_poses")),
            ("joint motion [deg]", plan.get("joint_motion_deg"))]
    body = "".join(f'<tr><td class="l">{e(k)}</td><td>'
                   f"{e(f'{v:.4g}' if isinstance(v, float) else str(v))}</td></tr>"
                   for k, v in rows if v is not None)
    return ("<h2>Pose plan</h2><table><thead><tr><th class=\"l\">figure</th><th>value</th>"
            f"</tr></thead><tbody>{body}</tbody></table>")
