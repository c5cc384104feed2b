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

__all__ = ["TrackerIdentification", "absorbed_parameters", "without_absorbed", "row_sigmas"]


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
    absorbed = set(absorbed_parameters(model))
    dropped = [n for n in model.identified if n in absorbed]
    kept = [n for n in model.identified if n not in absorbed]
    if not kept:
        raise InputError(f"{model.source}: the model identifies no parameter a tracker "
                         f"can see (its identified ones, {', '.join(dropped)}, are "
                         "absorbed by the stations and targets)")
    return (model.with_identified(kept) if dropped else model), dropped


class TrackerIdentification(Identification):
    """:class:`Identification` under its former name for tracker campaigns (the same
    problem: tracker rows are no longer solved apart)."""
