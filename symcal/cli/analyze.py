"""``symcal analyze``: what a campaign can identify, before or after a solve."""

from __future__ import annotations

import json

from ._common import EXIT_OK, _warn
from ._paths import FileRoles

def cmd_analyze(args) -> int:
    from ..analysis.identifiability import AnalysisSettings, analyze_campaign, format_analysis
    from ..measurements.campaign_csv import campaign_from_csv
    from ..kinematics.model_toml import load_model
    from ..fit.result import _clean, result_from_json
    from .._io import atomic_write

    model = load_model(args.model)
    campaign = campaign_from_csv(args.data, n_joints=model.n_joints)
    result = result_from_json(args.result) if args.result else None
    if result is not None:  # the model it was solved on (its terms too), on its campaign
        from ..fit.belongs import check_campaign, model_of_result
        model = model_of_result(result, model, args.result, args.model)
        check_campaign(result, campaign, args.result, args.data)
        left_out = [g for e in result.residuals.get("rejected_groups") or [] for g in e["groups"]]
        if left_out:  # the campaign the solve used: without the groups it left out as a whole
            from ..fit.groups import without_groups
            campaign = without_groups(campaign, left_out)
            _warn(f"{args.result} left out {', '.join(left_out)} as wrong as a whole: "
                  "analysed without them")
    from ..errors import InputError
    from ._common import sigmas_without_rows

    unused = sigmas_without_rows(args, campaign,
                                 lambda f: getattr(args, f[2:].replace("-", "_"), None) is not None)
    if unused:
        raise InputError(unused[0])
    a = analyze_campaign(model, campaign, result,
                         AnalysisSettings(sigma=args.sigma, scaling=args.scaling,
                                          sigma_contact=args.sigma_contact,
                                          sigma_spacing=args.sigma_spacing,
                                          sigma_tracker=args.tracker_sigma,
                                          tracker_ppm=args.tracker_ppm,
                                          sigma_tracker_angle=args.tracker_sigma_angle))
    print(format_analysis(a, {n: model.unit(n) for n in model.identified}))
    from ..measurements.checks import campaign_warnings, likely_unit_mistakes
    for w in likely_unit_mistakes(model, campaign) + campaign_warnings(model, campaign):
        _warn(w)
    if a["rank"] < a["n_parameters"]:
        _warn(f"rank deficient: {a['n_parameters'] - a['rank']} direction(s) cannot be "
              "identified from this campaign (see 'unidentifiable' above)")
    if args.json:
        text = json.dumps(_clean(a), indent=2, allow_nan=False)
        with atomic_write(args.json) as fh:
            fh.write(text + "\n")
    if args.plot:
        from ..plots import analysis_figure
        analysis_figure(a, args.plot)
    written = [p for p in (args.json, args.plot) if p]
    if written:
        print("wrote " + " and ".join(written))
    return EXIT_OK


def add_parsers(sub) -> None:
    """The ``analyze`` subcommand."""
    s = sub.add_parser("analyze", help="identifiability: rank, null space, base parameters, "
                                       "observability, predicted std")
    s.add_argument("--model", required=True)
    s.add_argument("--data", required=True, help="campaign CSV")
    s.add_argument("--result", help="evaluate at this result's parameters (default: nominal)")
    s.add_argument("--sigma", type=float, default=None,
                   help="point sigma [mm] (default 0.02, or the sigma the result's solve used)")
    s.add_argument("--sigma-contact", type=float, default=None,
                   help="contact-row sigma [mm] (default 0.2, or the sigma the result's solve "
                        "used, perhaps estimated)")
    s.add_argument("--sigma-spacing", type=float, default=None,
                   help="socket-spacing sigma [mm] (default 0.01, or the result's)")
    s.add_argument("--tracker-sigma", type=float, default=None,
                   help="tracker-row sigma [mm] per coordinate (default 0.02, or the "
                        "result's)")
    s.add_argument("--tracker-ppm", type=float, default=None,
                   help="tracker sigma proportional to the distance [um/m] (default 5, or "
                        "the result's)")
    s.add_argument("--tracker-sigma-angle", type=float, default=None,
                   help="tracker orientation sigma [deg] (default 0.01, or the result's)")
    s.add_argument("--scaling", choices=("norm", "range"), default="norm",
                   help="column scaling: unit norm (default) or expected deviation ranges")
    s.add_argument("--json", help="write the figures as JSON here")
    s.add_argument("--plot", help="write the singular values and correlations as a PNG here")
    s.set_defaults(func=cmd_analyze,
                    files=FileRoles(inputs=("model", "data", "result"),
                                    outputs=("json",),
                                    plots=("plot",)))
