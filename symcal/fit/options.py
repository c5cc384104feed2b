"""Settings of an identification: sigmas, bounds, outlier rejection, IPOPT options."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InputError

__all__ = ["SolveOptions", "DEFAULT_IPOPT", "AT_BOUND_RTOL"]


#: A deviation closer than this fraction of its bound range to a bound is "at" it.
AT_BOUND_RTOL = 1e-3

#: IPOPT options used unless the caller overrides them (merged {**defaults, **user}).
DEFAULT_IPOPT = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-9,
    "acceptable_tol": 1e-7,
    "acceptable_iter": 3,
    "max_iter": 300,
    # The start (nominal parameters, Fig. 7 sphere centres) is close to the
    # optimum and the bounds are far from it: a small monotone barrier
    # converges in about 7 iterations instead of 16.
    "mu_strategy": "monotone",
    "mu_init": 1e-6,
    "bound_relax_factor": 0.0,
}


#: The command-line option of each setting (for messages).
FLAGS = {"sigma_point": "--sigma", "sigma_distance": "--sigma-distance",
         "sigma_contact": "--sigma-contact", "sigma_spacing": "--sigma-spacing",
         "max_sigma_contact": "--max-sigma-contact", "max_sigma_factor": "--max-sigma-factor",
         "prior": "--prior", "errors": "--errors", "hessian": "--hessian", "outlier_alpha": "outlier_alpha",
         "outlier_alpha_contact": "outlier_alpha_contact", "sigma_tracker": "--tracker-sigma",
         "tracker_ppm": "--tracker-ppm", "sigma_tracker_angle": "--tracker-sigma-angle"}


@dataclass(frozen=True)
class SolveOptions:
    """Settings of one identification.

    Attributes
    ----------
    sigma_point : float, [mm]
        Standard deviation of the measured x and y of a point row.
    sigma_distance : float or None, [mm]
        Standard deviation of a distance residual; ``sqrt(2) * sigma_point``
        (two independent centrings across the gauge line) by default.
    sigma_contact : float, [mm]
        Standard deviation of each coordinate of a contact row (a ball seated
        in a socket by hand: the seating repeatability plus the arm's
        unmodelled errors). With `estimate_sigma_contact` (the default) it is
        where the estimate starts, and how it ends depends on the prior: with
        ``prior="evidence"`` and a model that declares a prior (the default
        for imported arms) the evidence loop estimates the sigma with the
        prior scales, and it may end below this value (0.12 mm on a clean
        Panda campaign); otherwise it is a floor: the sigma used is the larger
        of it and the scatter the contact residuals show. The public MUKCa Panda fits leave 0.2-0.35 mm
        RMS in 3-D (0.12-0.2 mm per coordinate), so 0.2 mm is used there
        unchanged; a less repeatable arm (a Kinova Gen3 lite scatters about
        1.2 mm per coordinate) gets its own, larger sigma.
    estimate_sigma_contact : bool
        Estimate the contact sigma from the data (variance-component
        estimation: the contact residuals' sum of squares over their share of
        the residual degrees of freedom, the hat matrix counting the prior),
        never below `sigma_contact` except in the evidence loop (see
        `sigma_contact`). Nobody knows in advance how well a
        hand-guided ball seats, or how large an arm's non-geometric errors
        are. A fixed sigma too small for the arm calls a calibration that is
        as good as the arm allows a ``poor fit``. The estimate serves the
        sigma factor, the standard deviations and the verdict; the fit keeps
        the weights of `sigma_contact`, i.e. the prior widens with the
        estimate (see :meth:`Identification.solve`). False uses
        `sigma_contact` as given.
    max_sigma_contact : float, [mm]
        With an estimated contact sigma the verdict is ``poor fit`` above
        this: no ball seated in a socket scatters several millimetres per
        coordinate about its centre, so the model or the joint data are wrong.
        On the public MUKCa data a wrong robot model, a reversed or swapped
        joint order or a flipped joint sign all give 126-325 mm; the least
        repeatable real arm there (a Gen3 lite on a mobile base) 1.2 mm.
    sigma_spacing : float, [mm]
        Standard deviation of a socket spacing: the plate's machining
        tolerance, not the contact scatter (a spacing is a machined length,
        and the estimated contact sigma never relaxes it). The default,
        0.01 mm, is an IT7 hole spacing over 50 mm (a 25 µm band); declare
        your plate's own with ``--sigma-spacing``.
    bounded : bool
        Apply the model's deviation bounds (False reproduces the paper's
        unbounded behaviour, including the Fig. 8 collapse).
    reject_outliers : bool
        Reject rows whose residual is improbably large (see `outlier_alpha`).
    outlier_alpha : float
        A row is rejected when its squared, scaled residual exceeds the
        chi-square quantile ``1 - outlier_alpha`` (2 dof for a point row, 1 for
        a distance pair). The scale is the larger of the robust scale
        ``sqrt(median(r^2) / median(chi2_dof))`` and the prior sigma.
    outlier_alpha_contact : float
        The same for contact rows (3 dof), against the robust scale of their
        own socket. Smaller, because hand-guided contacts carry large,
        configuration-dependent errors that are not outliers; a ball that left
        its socket (1-2 mm) is still found.
    max_rounds : int
        Solve-reject rounds at most.
    hessian : {"gauss-newton", "exact"}
        Hessian of the Lagrangian handed to IPOPT. Both come from CasADi's
        algorithmic differentiation; ``"gauss-newton"`` is ``J^T J`` of the
        weighted residuals (it drops ``sum r_k Hess(r_k)``, negligible at
        residuals of the size of the noise) and is about four times faster per
        solve; ``"exact"`` is the full second derivative.
    ipopt : dict
        IPOPT options merged over :data:`DEFAULT_IPOPT`.
    prior : {"evidence", "fixed"}
        How the scales of the model's Gaussian prior are chosen. ``"evidence"``
        (default): one scale for the lengths and one for the angles, those that
        maximise the marginal likelihood of the fit's own data (empirical
        Bayes, :mod:`symcal.fit.evidence`); the contact sigma is estimated in the
        same loop (with `estimate_sigma_contact`). The model's sds are the
        start. ``"fixed"``: the model's sds as declared. Models without a prior
        are not affected.
    errors : {"independent", "correlated"}
        The contact rows' error model. ``"independent"`` (default): every
        coordinate of every row has its own error of sd `sigma_contact`.
        ``"correlated"``: within a socket, errors change smoothly with the joint
        angles (white noise plus a Gaussian process; :mod:`symcal.fit.correlated`),
        their sizes chosen by the evidence; the fit is then generalised least squares,
        and its standard deviations count the correlation. Campaigns without contact
        rows are not affected.
    max_sigma_factor : float
        The verdict is ``poor fit`` when the posterior sigma factor
        ``sqrt(chi^2 / dof)`` exceeds this: the residuals are this many times
        larger than the sigmas say, so the model, the data or the sigmas are
        wrong (see :data:`VERDICTS`).
    sigma_tracker : float, [mm]
        The constant part ``a`` of an external instrument's position sigma per
        coordinate, ``a + b * distance`` as tracker data sheets give it.
    tracker_ppm : float, [um/m]
        Its part proportional to the target's distance from the instrument, ``b``.
    sigma_tracker_angle : float, [deg]
        The sigma of a ``tracker_pose`` row's orientation about each axis.
    """

    sigma_point: float = 0.02
    sigma_distance: float | None = None
    sigma_contact: float = 0.2
    estimate_sigma_contact: bool = True
    max_sigma_contact: float = 3.0
    sigma_spacing: float = 0.01
    bounded: bool = True
    reject_outliers: bool = True
    outlier_alpha: float = 1e-4
    outlier_alpha_contact: float = 1e-6
    max_rounds: int = 3
    hessian: str = "gauss-newton"
    ipopt: dict = field(default_factory=dict)
    max_sigma_factor: float = 3.0
    prior: str = "evidence"
    errors: str = "independent"
    sigma_tracker: float = 0.02
    tracker_ppm: float = 5.0
    sigma_tracker_angle: float = 0.01

    @property
    def sigma_distance_value(self) -> float:
        return math.sqrt(2.0) * self.sigma_point if self.sigma_distance is None else self.sigma_distance

    def check(self):
        """Refuse impossible settings; messages name the command-line option."""
        def flag(name):
            return FLAGS.get(name, name)

        if not self.tracker_ppm >= 0:
            raise InputError(f"{flag('tracker_ppm')} must be >= 0, got {self.tracker_ppm}")
        for name in ("sigma_point", "sigma_contact", "sigma_spacing", "max_sigma_contact",
                     "sigma_tracker", "sigma_tracker_angle"):
            if not getattr(self, name) > 0:
                raise InputError(f"{flag(name)} must be positive, got {getattr(self, name)}")
        if not self.sigma_distance_value > 0:
            raise InputError(f"{flag('sigma_distance')} must be positive")
        for name in ("outlier_alpha", "outlier_alpha_contact"):
            if not 0 < getattr(self, name) < 1:
                raise InputError(f"{flag(name)} must be in (0, 1), got {getattr(self, name)}")
        if self.prior not in ("evidence", "fixed"):
            raise InputError(f"{flag('prior')} must be 'evidence' or 'fixed', got {self.prior!r}")
        if self.errors not in ("independent", "correlated"):
            raise InputError(f"{flag('errors')} must be 'independent' or 'correlated', got "
                             f"{self.errors!r}")
        if self.hessian not in ("gauss-newton", "exact"):
            raise InputError(f"{flag('hessian')} must be 'gauss-newton' or 'exact', got "
                             f"{self.hessian!r}")
        if self.max_rounds < 1:
            raise InputError("max_rounds must be >= 1")
        if not self.max_sigma_factor > 0:
            raise InputError(f"{flag('max_sigma_factor')} must be positive, got "
                             f"{self.max_sigma_factor}")
