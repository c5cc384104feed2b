"""External instruments' rows (``tracker``, ``tracker_pose``) in the one identification.

Tracker rows are solved by :class:`symcal.fit.identify.Identification` with
every other kind, by IPOPT under the model's bounds: per station the
instrument -> base transform (6 unknowns) and per target its offset on the
flange (3, or 6 for a pose target) are nuisance unknowns like the sphere
centres, started from a closed-form fit (Kabsch on the nominal kinematics and
linear offsets, :func:`symcal.measurements.tracker.initial_tracker_frames`)
and eliminated by the Schur complement in the analysis
(:mod:`symcal.fit.tracker_layout` places them, :mod:`symcal.fit.rowfuns`
compiles their row functions).

What these rows cannot see, by structure: the base transform and ``theta1,
d1`` (each station's frame absorbs them), and the last joint's and the tool's
parameters (each target's offset absorbs them, a position target as a point,
a pose target as a frame). A campaign of tracker rows alone leaves them out of
the identified set, with a warning naming them; with camera or contact rows
beside, those rows may see them, and the rank test judges.
"""

from __future__ import annotations

from ..errors import InputError
from ..kinematics.model import KINDS as MDH_KINDS
from ..measurements.campaign import TRACKER_KINDS
from .identify import Identification
from .tracker_layout import row_sigmas

__all__ = ["TrackerIdentification", "absorbed_parameters", "absorbed_numerically",
           "without_absorbed", "row_sigmas", "ABSORBED_RTOL"]

#: A column whose norm falls below this fraction of its own once the stations and
#: targets are eliminated is absorbed by them.
ABSORBED_RTOL = 1e-6


def absorbed_parameters(model) -> list[str]:
    """Parameters an instrument's rows cannot see whatever the poses: ``theta1, d1`` (the
    station absorbs the base and what commutes with joint 1's motion), the last joint's and
    the tool's (the target absorbs them). A prismatic joint 1 sets a direction, not a line:
    the translations ``a1`` and, before a revolute joint 2, ``d2`` commute with it too."""
    n = model.n_joints
    out = ["theta1", "d1"]
    if model.is_prismatic(1):
        out += ["a1"] + (["d2"] if n > 1 and not model.is_prismatic(2) else [])
    return out + [f"{k}{i}" for i in (n, n + 1) for k in MDH_KINDS]


def without_absorbed(model, campaign, keep: bool = False):
    """``(model, dropped)``: `model` without the parameters of :func:`absorbed_parameters`
    when `campaign` has tracker rows alone (unless `keep`), and the names left out."""
    import numpy as np

    if keep or not len(campaign.tracker_rows) or \
            not np.all(np.isin(campaign.kind, TRACKER_KINDS)):
        return model, []
    absorbed = set(absorbed_parameters(model)) | set(absorbed_numerically(model, campaign))
    dropped = [n for n in model.identified if n in absorbed]
    kept = [n for n in model.identified if n not in absorbed]
    if not kept:
        raise InputError(f"{model.source}: the model identifies no parameter a tracker "
                         f"can see (its identified ones, {', '.join(dropped)}, are "
                         "absorbed by the stations and targets)")
    return (model.with_identified(kept) if dropped else model), dropped


def tracker_jacobian(ident, result, options):
    """``(J in file units, deviations [mm, deg])`` of `ident`'s rows at the nominal model or
    at `result`, the stations and targets at their closed-form start."""
    import numpy as np

    from ..measurements.centres import initial_sphere_centres

    dev = np.zeros(ident.nid)
    if result is not None:
        dev = np.array([result.parameters.get(n, {}).get("deviation", 0.0) for n in ident.names])
    p_file = ident.model.with_deviations(dict(zip(ident.names, dev))).nominal_vector()
    c = ident.campaign
    start = ident.tracker_start(p_file=p_file)
    x = np.zeros(ident.nx)
    x[:ident.nid] = dev / ident.x_to_file
    # the start's kinematics already carry the deviations: evaluate at zero increments
    # of the stations and targets, with the identified deviations in d
    data = ident._data(c.xyz, np.ones(c.n_rows, bool), options,
                       initial_sphere_centres(ident.chain, c), T0=start)
    _, J = ident.evaluate(x, data)
    J = J.copy()
    J[:, :ident.nid] /= ident.x_to_file
    return J, dev


def vanishing_columns(model, campaign, names) -> list[str]:
    """Of `names`, those whose Jacobian column vanishes (below :data:`ABSORBED_RTOL` of its
    own norm) once the stations' frames and the targets' offsets are eliminated, at the
    nominal model and `campaign`'s rows."""
    import numpy as np

    from .information import eliminate_nuisance
    from .options import SolveOptions

    ext = Identification(model.with_identified(list(names)), campaign, compiled=False,
                         keep_absorbed=True)  # one Jacobian: the SX VM, no compile
    J, _ = tracker_jacobian(ext, None, SolveOptions())
    left = np.linalg.norm(eliminate_nuisance(J, ext.nid), axis=0)
    raw = np.linalg.norm(J[:, :ext.nid], axis=0)
    return [n for n, a, b in zip(ext.names, left, raw) if a <= ABSORBED_RTOL * max(b, 1e-300)]


def absorbed_numerically(model, campaign, n_poses: int = 30, seed: int = 0) -> list[str]:
    """The identified parameters the stations and targets absorb whatever the poses, beyond
    :func:`absorbed_parameters`' structural list (e.g. a joint turning about an axis parallel
    to a prismatic joint 1, which moves the arm as a station's rotation does): their columns
    vanish after the elimination at `n_poses` random joint values inside the limits for each
    of `campaign`'s stations and targets (its structure, not its poses: a campaign too small
    to fix a station is judged by the rank, not emptied here)."""
    import numpy as np

    rest = [n for n in model.identified if n not in set(absorbed_parameters(model))]
    if not rest:
        return []
    rng = np.random.default_rng(seed)
    lim = np.asarray(model.limits, float)
    c = campaign
    first = [int(np.flatnonzero((c.kind == k) & (c.group == g))[0])
             for k, g in dict.fromkeys(zip(c.kind, c.group))]
    rows = np.repeat(first, n_poses)  # each station/target's first row, n_poses times
    q = rng.uniform(lim[:, 0], lim[:, 1], (len(rows), model.n_joints))
    rand = type(c)(c.kind[rows], c.group[rows], q, c.xyz[rows], c.length[rows],
                   np.arange(1, len(rows) + 1), c.source,
                   None if c.std is None else c.std[rows], None if c.quat is None else c.quat[rows])
    return vanishing_columns(model, rand, rest)


class TrackerIdentification(Identification):
    """:class:`Identification` under its former name for tracker campaigns (the same
    problem: tracker rows are no longer solved apart)."""
