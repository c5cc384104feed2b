"""The inputs of ``symcal plan`` read from its options: the spheres to plan for and the task
poses."""

from __future__ import annotations

from ..errors import InputError


def plan_spheres(args, model):
    """The spheres to plan for (``{name: centre}``, mm) and the campaign to augment, if any."""
    import numpy as np

    from ..measurements.campaign_csv import campaign_from_csv
    from ..planning.candidates import sphere_grid, spheres_from_csv

    given = [x for x in (args.spheres, args.sphere_candidates, args.sphere_grid) if x]
    augment = None
    if args.augment:
        augment = campaign_from_csv(args.augment, model.n_joints)
    if len(given) > 1:
        raise InputError("give one of --spheres, --sphere-candidates and --sphere-grid")
    if args.sphere_grid:
        spheres = sphere_grid(args.sphere_grid)
    elif given:
        spheres = spheres_from_csv(given[0])
    elif augment is not None:
        from ..measurements.centres import initial_sphere_centres
        from ..kinematics.chain import Chain
        C0 = initial_sphere_centres(Chain(model), augment)
        spheres = {g: np.asarray(c) for g, c in zip(augment.sphere_groups, C0)}
    else:
        raise InputError("give --spheres SPHERES.csv (name,x,y,z in mm), --sphere-candidates, "
                         "--sphere-grid, or --augment CAMPAIGN.csv")
    if (args.sphere_candidates or args.sphere_grid) and args.n_spheres is None:
        raise InputError("--sphere-candidates / --sphere-grid choose spheres: give --n-spheres k")
    return spheres, augment



def task_poses(path, model):
    """Joint angles [deg] of `model` from a CSV whose header has q1..qn (other columns are
    ignored); angles that look like radians are refused."""
    import numpy as np

    from ..measurements.campaign import CampaignError
    from ..measurements.campaign_csv import _number
    from ..measurements.campaign_csv import csv_table
    line0, header, rows = csv_table(path, "a task-poses file (q1..qn)")
    from ..measurements.units import check_joint_units
    want = [f"q{k + 1}" for k in range(model.n_joints)]
    missing = [w for w in want if w not in header]
    if missing:
        raise CampaignError(f"the header has no {', '.join(missing)}", str(path), line0)
    cols = [header.index(w) for w in want]
    out = []
    for line, fields in rows:
        if len(fields) != len(header):
            raise CampaignError(f"expected {len(header)} fields, got {len(fields)}", str(path),
                                line, min(len(fields), len(header)) + 1)
        out.append([_number(fields[c], str(path), line, c + 1, want[k]) for k, c in enumerate(cols)])
    if not out:
        raise CampaignError("no task poses", str(path))
    check_joint_units(out, model, str(path))
    return np.array(out)
