"""Which joint-error terms a model carries (:class:`Terms`), and a model with them
(:func:`with_terms`): what ``--nongeometric h<k> | compliance`` builds
(:mod:`symcal.analysis.nongeometric`), and the fit a contact campaign's groups are judged
at (:meth:`symcal.fit.identify.Identification.group_judge`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..errors import InputError
from .model import (COMPLIANCE_PRIOR_DEG_PER_NM, HARMONIC_PRIOR_DEG, compliance_names,
                    harmonic_names)

__all__ = ["Terms", "with_terms"]


@dataclass(frozen=True)
class Terms:
    """Which joint-error terms: harmonics up to `order` (0: none) and gravity `compliance`."""

    order: int = 0
    compliance: bool = False

    @property
    def label(self) -> str:
        parts = (["compliance"] if self.compliance else []) + \
            ([f"h{self.order}"] if self.order else [])
        return "+".join(parts) or "geometric"


def with_terms(model, terms: Terms, joints=None, prior_deg: float = HARMONIC_PRIOR_DEG,
               prior_compliance: float = COMPLIANCE_PRIOR_DEG_PER_NM):
    """A copy of the geometric part of `model` with the joint-error `terms`, identified.

    Parameters
    ----------
    terms : Terms
    joints : iterable of int, optional
        1-based joints that get terms; every joint by default.
    prior_deg, prior_compliance : float
        The start of the terms' prior scales [deg, deg/(N m)] (the evidence
        chooses the scales).
    """
    base = model.geometric()
    # a joint-error term follows a joint's angle: revolute joints only by default
    joints = list([j for j in range(1, model.n_joints + 1) if not model.is_prismatic(j)]
                  if joints is None else joints)
    for j in joints:
        if not 1 <= int(j) <= model.n_joints:
            raise InputError(f"joint-error terms on joint {j}, but {model.name} has joints "
                             f"1..{model.n_joints}")
    names = harmonic_names(joints, terms.order)
    prior = {n: float(prior_deg) for n in names}
    if terms.compliance:
        comp = compliance_names(joints)
        names += comp
        prior.update({n: float(prior_compliance) for n in comp})
    if not names:
        return base
    m = base.with_terms(names)
    return replace(m, prior={**m.prior, **prior})
