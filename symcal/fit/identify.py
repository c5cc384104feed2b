"""Parameter identification: one NLP built once, solved with IPOPT under bounds.

``Identification(model, campaign).solve(options) -> Result``.

:class:`Identification` only orchestrates; each stage has a room of its own:

- :mod:`.layout`: data packing (where every row sits in the NLP; an external
  instrument's stations and targets: :mod:`.tracker_layout`);
- :mod:`.problem`: the NLP assembled from the mapped row functions;
- :mod:`.robust`: outlier rounds and the contact sigma the residuals show;
- :mod:`.prior`: the prior's widths, declared or chosen by the evidence;
- :mod:`.polish`: the exact line search along flat directions;
- :mod:`.summary`: the :class:`Result`, its standard deviations and verdict.

Every datum (joint angles, measurements, gauge lengths, per-row weights, the
prior precision) enters as an NLP parameter: the solver is built once, and
new noise draws, rejected rows or other sigmas only change parameter values.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from . import evidence
from ..measurements.campaign import Campaign
from ..kinematics.chain import Chain
from ..errors import InputError
from ..kinematics.model import RobotModel
from .result import Result
from .rowfuns import decision_units, row_functions
from ._threads import one_blas_thread
from ..measurements.centres import initial_sphere_centres
from .layout import Layout
from .options import AT_BOUND_RTOL, DEFAULT_IPOPT, SolveOptions
from .polish import polish_flat_directions
from .prior import declared_prior, evidence_loop, flat_evidence
from .problem import Problem, prior_precision
from .robust import contact_sigma, reject_rows, tracker_inliers
from .summary import SolveRun, assemble_result
from .verdict import VERDICTS, verdict_of

__all__ = ["SolveOptions", "Identification", "identify", "DEFAULT_IPOPT", "AT_BOUND_RTOL",
           "VERDICTS", "verdict_of"]


class Identification:
    """The identification problem for one model and one campaign structure.

    Parameters
    ----------
    model : RobotModel
        Nominal model; its ``identified`` parameters are estimated and its
        bounds apply when ``SolveOptions.bounded``.
    campaign : Campaign
    bounds : dict, optional
        ``{name: (lower, upper)}`` deviation overrides [mm or deg].
    compiled : bool
        Run the row functions as compiled C (see :mod:`symcal.fit.rowfuns`).
    keep_absorbed : bool
        A campaign of tracker rows alone leaves out the parameters its stations and targets
        absorb (:func:`symcal.fit.tracker.absorbed_parameters`), with a warning; True keeps
        them (for the analysis, which measures that the rows do not see them).

    Notes
    -----
    Construction builds the CasADi NLP once; every :meth:`solve` reuses it and
    only changes parameter values. A solve never changes its inputs.
    """

    def __init__(self, model: RobotModel, campaign: Campaign, bounds: dict | None = None,
                 compiled: bool = True, keep_absorbed: bool = False):
        from .tracker import without_absorbed

        t0 = time.perf_counter()
        if bounds:
            model = model.with_bounds(bounds)
        if not model.identified:
            raise InputError(f"{model.source}: the model identifies no parameter "
                             "(every 'identify' list is empty)")
        campaign.validate(model.n_joints)
        #: the parameters left out because the stations and targets absorb them
        model, self.dropped = without_absorbed(model, campaign, keep_absorbed)
        self.model, self.campaign = model, campaign
        self.chain = Chain(model)
        self.names = model.identified
        self.nid = len(self.names)
        #: multiply a decision variable by these to get the internal deviation [mm, rad]
        #: and the file deviation [mm, deg]
        self.x_to_internal, self.x_to_file = decision_units(model)
        self.layout = lay = Layout(campaign, self.nid)
        kinds = [k for k, present in (("point", len(lay.point_rows)), ("distance", len(lay.pairs)),
                                      ("contact", len(lay.contact_rows))) if present]
        kinds += sorted({g[0] for g in lay.tracker.groups})
        self.rows = row_functions(self.chain, self.x_to_internal, compiled, kinds)
        self.nx, self.groups, self.point_rows, self.pairs = lay.nx, lay.groups, lay.point_rows, lay.pairs
        self._prior_precision = prior_precision(model, self.names, self.x_to_file, self.nx)
        self.problem = Problem(model, lay, self.rows, self.x_to_file)
        self.build_time = time.perf_counter() - t0

    def _data(self, xyz, keep, options: SolveOptions, C0, prior=None, T0=None):
        """Numeric inputs of every mapped call, and the flat NLP parameter vector
        (:meth:`Layout.pack`); `prior` is the prior precision (the model's by default), `T0`
        the tracker rows' start (by default the closed-form start of `xyz`)."""
        precision = self._prior_precision if prior is None else prior
        if T0 is None and self.layout.tracker.groups:
            T0 = self.tracker_start(xyz)
        return self.layout.pack(xyz, keep, options, C0, precision, bool(self.model.prior), T0)

    def tracker_start(self, xyz=None, p_file=None) -> dict:
        """The closed-form start of the stations and targets from the measurements `xyz`
        (default the campaign's) on the kinematics `p_file` (default the nominal);
        remembered for the last `xyz`."""
        xyz = self.campaign.xyz if xyz is None else np.asarray(xyz, float)
        key = (xyz.tobytes(), None if p_file is None else np.asarray(p_file).tobytes())
        if getattr(self, "_start_key", None) != key:
            self._start = self.layout.tracker.start(self.chain, self.campaign.with_xyz(xyz),
                                                    p_file)
            self._start_key = key
        return self._start

    def evaluate(self, x, data):
        """Weighted residuals of every kind and their Jacobian (:meth:`Problem.evaluate`)."""
        return self.problem.evaluate(x, data)

    def residuals_and_jacobian(self, x, data):
        """``(point residuals (n, 2), distance residuals (n_pairs,), J)``; see :meth:`evaluate`."""
        res, J = self.evaluate(x, data)
        return res["point"], res["distance"], J

    def weighted_residuals(self, x, xyz=None, options: SolveOptions | None = None) -> dict:
        """Weighted residuals of every kind at decision vector `x` (all rows kept).

        The centres start from :func:`initial_sphere_centres` of `xyz`.
        Returns the ``res`` dict of :meth:`evaluate`.
        """
        options = options or SolveOptions()
        xyz = self.campaign.xyz if xyz is None else np.asarray(xyz, float)
        C0 = initial_sphere_centres(self.chain, self.campaign.with_xyz(xyz))
        data = self._data(xyz, np.ones(self.campaign.n_rows, bool), options, C0)
        return self.evaluate(np.asarray(x, float), data)[0]

    def bounds(self, options: SolveOptions):
        """Bounds on the decision vector (deviations scaled, sphere offsets free)."""
        return self.problem.bounds(options.bounded)

    def solve(self, options: SolveOptions | None = None, xyz=None, x0=None) -> Result:
        """Identify the parameters.

        Parameters
        ----------
        options : SolveOptions, optional
        xyz : ndarray, shape (n_rows, 3), [mm], optional
            Measurements to use instead of the campaign's (same poses), e.g.
            a new noise draw in a Monte-Carlo study.
        x0 : ndarray, optional
            Initial decision vector (zeros: nominal parameters, initial spheres).

        Returns
        -------
        Result
            ``success`` is False, with IPOPT's status, when IPOPT did not
            converge; the values are then not a calibration.
        """
        with one_blas_thread():
            result = self._solve(options, xyz, x0)
            options = options or SolveOptions()
            if options.reject_outliers and result.success and xyz is None:
                result = self._without_outlying_groups(result, options)
            return result

    def refit_without(self, groups, options: SolveOptions | None = None) -> Result:
        """The solve (without the group test) of the campaign without `groups` and the spacing
        rows that name them (:func:`symcal.fit.groups.without_groups`); InputError when what
        is left is not a campaign."""
        from .groups import without_groups

        reduced = without_groups(self.campaign, groups)
        return Identification(self.model, reduced, compiled=self.rows.compiled,
                              keep_absorbed=True)._solve(options or SolveOptions(), None, None)

    def group_judge(self, result, options: SolveOptions | None = None):
        """The fit the group test (:mod:`symcal.fit.groups`) reads: ``(identification,
        result)``. When the model has no joint-error terms, a fit with the terms
        :data:`symcal.fit.groups.JUDGE_TERMS` (the evidence scales them to what the data
        support): model error that follows the joints' angles differs from socket to socket
        and drifts in the order a hand-guided arm records its rows, and would read as a group
        wrong as a whole. Otherwise (a campaign that is not of contact rows alone, or has
        fewer than MIN_GROUPS sockets; the terms are no model of these rows; or that fit does
        not converge): this one and `result`."""
        from ..kinematics.terms import Terms, with_terms
        from .groups import JUDGE_TERMS, judged_with_terms

        if self.model.terms or not judged_with_terms(self.campaign):
            return self, result
        try:
            m = with_terms(self.model, Terms(*JUDGE_TERMS))
            if not m.terms:  # no revolute joint to carry a term
                return self, result
            judge = Identification(m, self.campaign, compiled=self.rows.compiled,
                                   keep_absorbed=True)
            first = judge._solve(options or SolveOptions(), None, None)
        except InputError:
            return self, result
        return (judge, first) if first.success else (self, result)

    def _without_outlying_groups(self, result, options) -> Result:
        """Leave out the groups (sockets, spheres, plate positions) wrong as a whole
        (:func:`symcal.fit.groups.outlying_groups`, at :meth:`group_judge`'s fit) and solve
        again, naming them."""
        from .belongs import solved_on
        from .groups import outlying_groups

        judge, first = self.group_judge(result, options)
        made = {}

        def refit(groups):  # the suspect judged at a fit it did not pull (groups.unit_scores)
            try:
                made[tuple(groups)] = judge.refit_without(groups, options)
            except InputError:
                return None
            return made[tuple(groups)] if made[tuple(groups)].success else None

        bad = outlying_groups(judge.model, first, self.campaign, refit=refit)
        if not bad:
            return result
        groups = [g for e in bad for g in e["groups"]]
        try:
            again = (made.get(tuple(groups)) if judge is self else None) \
                or self.refit_without(groups, options)
        except InputError as exc:  # what is left is not a campaign: say so, keep the fit
            result.warnings.append(f"groups wrong as a whole, kept (without them: {exc}): "
                                   + ", ".join(e["name"] for e in bad))
            return result
        gone = sorted(int(v) for v in self.campaign.line[np.isin(self.campaign.group, groups)])
        res = again.residuals
        res.update(rows_rejected=res["rows_rejected"] + len(gone),
                   rejected_lines=sorted(res["rejected_lines"] + gone),
                   rejected_groups=bad)
        names = "; ".join(f"{'position' if len(e['groups']) > 1 else e['kind'] + ' group'} "
                          f"{e['name']!r} ({e['rows']} rows, {e['rms_mm']:.3g} mm RMS, "
                          f"z {e['z']:.1f}, {e['test']})" for e in bad)
        again.warnings.insert(0, "left out as wrong as a whole (moved, mislabelled or another "
                              "tool: its rows scatter far more than the other groups', or "
                              f"shift in the order they were recorded): {names}")
        again.solver["solved_on"] = solved_on(self.model, self.campaign)
        return replace(again, campaign=self.campaign.source)

    def _solve(self, options, xyz, x0) -> Result:
        options = options or SolveOptions()
        options.check()
        floor_contact = options.sigma_contact
        c = self.campaign
        xyz = c.xyz if xyz is None else np.asarray(xyz, float)
        if xyz.shape != c.xyz.shape:
            raise InputError(f"xyz must have shape {c.xyz.shape}, got {xyz.shape}")
        t0 = time.perf_counter()
        C0 = initial_sphere_centres(self.chain, c.with_xyz(xyz))
        # The objective is a sum over residuals: scaled by their number, IPOPT's
        # tolerances become relative and do not depend on the campaign size.
        scaling = {"obj_scaling_factor": 1.0 / max(1, self.layout.n_residuals)}
        solver = self.problem.solver({**DEFAULT_IPOPT, **scaling, **options.ipopt}, options.hessian)
        lbx, ubx = self.bounds(options)
        x = np.zeros(self.nx) if x0 is None else np.asarray(x0, float).copy()
        x = np.clip(x, lbx, ubx)
        keep = np.ones(c.n_rows, bool)
        x, stats, iterations, rounds = self._rounds(solver, x, xyz, keep, options, C0, lbx, ubx)
        groups = evidence.prior_groups(self.model, self.names) if options.prior == "evidence" \
            else None
        precision, prior_info, shown = self._prior_precision, declared_prior(self.model, self.names), None
        if groups is not None and stats["success"]:
            x, options, precision, prior_info, stats, it = evidence_loop(
                self.problem, solver, lambda o, p: self._data(xyz, keep, o, C0, p), x, options,
                keep, (lbx, ubx), groups, stats, self._prior_precision)
            iterations += it
            if prior_info["sigma_contact_mm"] is not None:
                shown = prior_info["sigma_contact_mm"]
        data = self._data(xyz, keep, options, C0, precision)
        if options.prior == "evidence" and not self.model.prior and stats["success"]:
            prior_info = flat_evidence(self.problem, x, data, keep, options)
        if options.bounded and stats["success"]:
            polished = polish_flat_directions(self.problem, x, data, lbx, ubx)
            if polished is not None:
                sol = solver(x0=polished, p=data["P"], lbx=lbx, ubx=ubx)
                if solver.stats()["success"]:
                    stats = solver.stats()
                    iterations += int(stats.get("iter_count", 0))
                    x = np.asarray(sol["x"]).ravel()
        if shown is None and options.estimate_sigma_contact and len(self.layout.contact_rows):
            # The contact sigma the residuals show. Above the floor it replaces it
            # for the sigma factor, the standard deviations and the verdict, which
            # then judge the fit against the arm's own scatter (the weights of the
            # solve keep the floor: see DESIGN.md, "contact sigma").
            shown = contact_sigma(self.problem, x, data, keep, options.sigma_contact)
            if shown > options.sigma_contact:
                options = replace(options, sigma_contact=shown)
                data = self._data(xyz, keep, options, C0, precision)
        whiten, errors, why = None, None, None
        if options.errors == "correlated":
            if not len(self.layout.contact_rows):
                why = "the campaign has no contact rows, the only rows it models"
            elif not stats["success"]:
                why = "the solve did not converge"
            else:
                out = self._correlated(x, data, keep, options, precision, lbx, ubx)
                if out is None:
                    why = "every contact row was rejected"
                elif isinstance(out, str):
                    why = out
                else:
                    x, errors, whiten = out
        run = SolveRun(stats, time.perf_counter() - t0, iterations, rounds, floor_contact, shown,
                       prior_info, self.build_time, tuple(self.dropped))
        result = assemble_result(self.problem, self.names, x, data, keep, options, run, whiten)
        if options.errors == "correlated":
            result.solver["errors"] = errors.as_dict() if errors is not None else {
                "model": "independent", "reason": why}
        return result

    def _correlated(self, x, data, keep, options, precision, lbx, ubx):
        """Generalised least squares with contact errors correlated within a socket
        (:func:`symcal.fit.correlated.fit_correlated`) from the converged `x`: ``(x, model,
        whiten)``, or a string saying why the independent model stands."""
        from .correlated import fit_correlated

        _, J = self.evaluate(x, data)
        S, _ = evidence._inverse(J.T @ J + np.diag(precision))  # the settling scale of a step
        std = np.sqrt(np.clip(np.diag(S), 0.0, None))
        return fit_correlated(self.problem, x, data, keep, options.sigma_contact, precision,
                              (lbx, ubx), std)

    def _rounds(self, solver, x, xyz, keep, options, C0, lbx, ubx):
        """Solve, reject outliers, solve again, until no row is rejected (`keep` in place)."""
        iterations, rounds = 0, 0
        ones = np.ones(self.campaign.n_rows, bool)
        for rounds in range(1, options.max_rounds + 1):
            data = self._data(xyz, keep, options, C0)
            sol = solver(x0=x, p=data["P"], lbx=lbx, ubx=ubx)
            stats = solver.stats()
            iterations += int(stats.get("iter_count", 0))
            x = np.asarray(sol["x"]).ravel()
            if not stats["success"] or not options.reject_outliers:
                break
            data_all = self._data(xyz, ones, options, C0)
            new = reject_rows(self.problem, x, data_all, keep, options)
            tracker = tracker_inliers(self.problem, x, data_all, keep, options)
            rows = self.layout.tracker.rows
            if not new and (tracker is None or np.array_equal(tracker, keep[rows])):
                break
            keep[new] = False
            if tracker is not None:
                keep[rows] = tracker
        return x, stats, iterations, rounds


def identify(model: RobotModel, campaign: Campaign, options: SolveOptions | None = None,
             bounds: dict | None = None) -> Result:
    """Build and solve in one call: ``Identification(model, campaign, bounds).solve(options)``."""
    return Identification(model, campaign, bounds).solve(options)
