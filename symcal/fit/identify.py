"""Parameter identification: one NLP built once, solved with IPOPT under bounds.

``Identification(model, campaign).solve(options) -> Result``.

Decision variables are the deviations of the identified parameters (lengths
in mm, angles in mrad, so that all are of order 0.1-10) and the offsets of
the sphere centres from their initial guess (mm). Every datum (joint angles,
measurements, gauge lengths, per-row weights) enters as an NLP parameter: the
solver is built once, and new noise draws, rejected rows or other sigmas only
change parameter values. Observations of one kind are evaluated through
``Function.map``, so memory grows linearly with the number of rows.

The objective is ``0.5 * sum(w_i^2 r_i^2)`` with ``w_i = 1 / sigma_kind`` for a
kept row and 0 for a rejected one.
"""

from __future__ import annotations

import time
from dataclasses import replace

import casadi as ca
import numpy as np

from . import evidence, information
from ..measurements import checks
from ..measurements.campaign import MIN_CONTACT_ROWS, MIN_POINT_ROWS, Campaign
from ..kinematics.chain import Chain
from ..errors import InputError
from ..kinematics.model import RobotModel
from .result import Result
from .rowfuns import decision_units, row_functions
from ._threads import one_blas_thread
from ..measurements.centres import _DIM, initial_sphere_centres
from .options import AT_BOUND_RTOL, DEFAULT_IPOPT, SolveOptions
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

    Notes
    -----
    Construction builds the CasADi NLP once; every :meth:`solve` reuses it and
    only changes parameter values. A solve never changes its inputs.
    """

    def __init__(self, model: RobotModel, campaign: Campaign, bounds: dict | None = None,
                 compiled: bool = True):
        t0 = time.perf_counter()
        if bounds:
            model = model.with_bounds(bounds)
        if not model.identified:
            raise InputError(f"{model.source}: the model identifies no parameter "
                             "(every 'identify' list is empty)")
        campaign.validate(model.n_joints)
        self.model, self.campaign = model, campaign
        self.chain = Chain(model)
        self.names = model.identified
        nid = self.nid = len(self.names)
        #: multiply a decision variable by these to get the internal deviation [mm, rad]
        #: and the file deviation [mm, deg]
        self.x_to_internal, self.x_to_file = decision_units(model)
        self.rows = row_functions(self.chain, self.x_to_internal, compiled)

        self.point_rows = campaign.point_rows
        self.contact_rows = np.flatnonzero(campaign.kind == "contact")
        self.pairs = campaign.distance_pairs
        self.spacings = campaign.spacing_pairs()
        self.centre_groups = campaign.centre_groups
        self.groups = tuple(g for _, g in self.centre_groups)
        self.group_kind = tuple(k for k, _ in self.centre_groups)
        gidx = {g: k for k, g in enumerate(self.groups)}
        #: campaign row indices of each group's rows
        self.group_rows = [np.flatnonzero((campaign.group == g) & (campaign.kind == k))
                           for k, g in self.centre_groups]
        rows_of = {"point": self.point_rows, "contact": self.contact_rows}
        #: position of each group's rows among the rows of its kind
        self._pos = [np.searchsorted(rows_of[k], rows)
                     for k, rows in zip(self.group_kind, self.group_rows)]
        self._spacing_idx = [(i, gidx[a], gidx[b], L) for i, a, b, L in self.spacings]
        self.nx = nid + 3 * len(self.groups)
        #: residuals of the whole campaign, rows of J in this order: point rows
        #: (x, y), contact rows (x, y, z), distance pairs, spacings
        self.n_residuals = (2 * len(self.point_rows) + 3 * len(self.contact_rows)
                            + len(self.pairs) + len(self.spacings))
        self._row0 = {"point": 0, "contact": 2 * len(self.point_rows),
                      "distance": 2 * len(self.point_rows) + 3 * len(self.contact_rows)}
        self._row0["spacing"] = self._row0["distance"] + len(self.pairs)
        self._maps = {}
        self._build()
        self._solvers = {}
        self.build_time = time.perf_counter() - t0

    # -- NLP ---------------------------------------------------------------------
    def _build(self):
        """Symbolic objective, gradient and Hessians over mapped row functions."""
        n, nid, G = self.model.n_joints, self.nid, len(self.groups)
        x = ca.MX.sym("x", self.nx)
        d = x[:nid]
        pars = []

        def par(name, rows, cols):
            sym = ca.MX.sym(name, rows, cols)
            pars.append(sym)
            return sym

        C0 = par("C0", 3, G)
        calls = []  # (kind, mapped inputs, centre index or None, count)
        for k, (kind, rows) in enumerate(zip(self.group_kind, self.group_rows)):
            m = len(rows)
            ins = [par(f"Q{k}", n, m), par(f"Y{k}", 3, m), d, C0[:, k] + x[nid + 3 * k: nid + 3 * k + 3],
                   par(f"W{k}", 1, m)]
            calls.append((kind, ins, k, m))
        Nd = len(self.pairs)
        if Nd:
            ins = [par("Q1", n, Nd), par("Y1", 3, Nd), par("Q2", n, Nd), par("Y2", 3, Nd),
                   par("L", 1, Nd), d, par("Wd", 1, Nd)]
            calls.append(("distance", ins, None, Nd))
        Ns = len(self._spacing_idx)
        r_spacing = None
        if Ns:
            Ls, Ws = par("Ls", 1, Ns), par("Ws", 1, Ns)
            centre = [C0[:, k] + x[nid + 3 * k: nid + 3 * k + 3] for k in range(G)]
            r_spacing = ca.vertcat(*[Ws[j] * (Ls[j] - ca.norm_2(centre[a] - centre[b]))
                                     for j, (_, a, b, _) in enumerate(self._spacing_idx)])
            J_spacing = ca.jacobian(r_spacing, x)
        w2 = None
        #: The model's prior precision of each decision variable (0: no prior).
        #: It enters the NLP as a parameter, so that the prior scales chosen by
        #: the evidence (:mod:`symcal.fit.evidence`) only change parameter values.
        self._prior_precision = np.zeros(self.nx)
        if self.model.prior:
            sd = np.array([self.model.prior.get(nm, np.inf) for nm in self.names])
            self._prior_precision[:nid] = (self.x_to_file / sd) ** 2
            w2 = par("Wp", nid, 1)
        P = ca.vertcat(*[ca.vec(s) for s in pars])

        def summed(kind, key, ins, m):
            f = getattr(self.rows, kind)[key] if key != "fgh_exact" else self.rows.exact(kind)
            n_out = f.n_out()
            return f.map(m, [False] * f.n_in(), [True] * n_out)(*ins)

        def assemble(key):
            """Sum the mapped row outputs into f, the gradient and the Hessian."""
            f_tot, g_d, H_dd = 0, ca.MX.zeros(nid), ca.MX.zeros(nid, nid)
            g_c, H_dc, H_cc = [], [], []
            for kind, ins, k, m in calls:
                out = summed(kind, key, ins, m)
                out = list(out) if isinstance(out, (list, tuple)) else [out]
                f_tot = f_tot + out[0]
                if len(out) > 1:
                    g_d += out[1][:nid]
                    if k is not None:
                        g_c.append(out[1][nid:])
                if len(out) > 2:
                    H_dd += out[2][:nid, :nid]
                    if k is not None:
                        H_dc.append(out[2][:nid, nid:])
                        H_cc.append(out[2][nid:, nid:])
            grad = ca.vertcat(g_d, *g_c)
            if w2 is not None:  # the model's Gaussian prior on the deviations
                f_tot = f_tot + 0.5 * ca.dot(w2, d * d)
                if key != "f":
                    grad = grad + ca.vertcat(w2 * d, ca.DM.zeros(self.nx - nid))
            if r_spacing is not None:
                f_tot = f_tot + 0.5 * ca.sumsqr(r_spacing)
                if key != "f":
                    grad = grad + ca.mtimes(J_spacing.T, r_spacing)
            if not key.startswith("fgh"):
                return f_tot, grad, None
            # Robot block, robot-centre blocks, block-diagonal centre blocks.
            blocks = [[H_dd] + H_dc] + [[H_dc[k].T] + [H_cc[k] if j == k else ca.MX(3, 3)
                                                       for j in range(G)] for k in range(G)]
            H = ca.blockcat(blocks)
            if r_spacing is not None:  # couples the two centres of every spacing
                H = H + ca.mtimes(J_spacing.T, J_spacing)
            if w2 is not None:
                H = H + ca.diag(ca.vertcat(w2, ca.DM.zeros(self.nx - nid)))
            return f_tot, grad, H

        f, _, _ = assemble("f")
        _, grad, _ = assemble("fg")
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", 0)
        self._fun_f = ca.Function("nlp", [x, P], [f, ca.MX(0, 1)], ["x", "p"], ["f", "g"])
        self._fun_grad = ca.Function("nlp_grad_f", [x, P], [f, grad], ["x", "p"], ["f", "grad"])
        self._jac_g = ca.Function("nlp_jac_g", [x, P], [ca.MX(0, 1), ca.MX(0, self.nx)],
                                  ["x", "p"], ["g", "jac_g"])
        self._hess, self._hess_built = {}, {}
        for key, name in (("fgh", "gauss-newton"), ("fgh_exact", "exact")):
            self._hess[name] = (lambda key=key: ca.Function(
                "nlp_hess_l", [x, P, lam_f, lam_g], [ca.triu(lam_f * assemble(key)[2])],
                ["x", "p", "lam_f", "lam_g"], ["hess"]))

    def _solver(self, ipopt: dict, hessian: str):
        key = (hessian, tuple(sorted((k, repr(v)) for k, v in ipopt.items())))
        if key not in self._solvers:
            if hessian not in self._hess_built:
                self._hess_built[hessian] = self._hess[hessian]()
            hess = self._hess_built[hessian]
            opts = {"ipopt": ipopt, "print_time": False, "error_on_fail": False,
                    "grad_f": self._fun_grad, "hess_lag": hess, "jac_g": self._jac_g}
            self._solvers[key] = ca.nlpsol("symcal_identification", "ipopt", self._fun_f, opts)
        return self._solvers[key]

    # -- data -------------------------------------------------------------------
    def _sigma(self, kind, options: SolveOptions) -> float:
        return {"point": options.sigma_point, "contact": options.sigma_contact,
                "distance": options.sigma_distance_value, "spacing": options.sigma_spacing}[kind]

    def _data(self, xyz, keep, options: SolveOptions, C0, prior=None):
        """Numeric inputs of every mapped call, and the flat NLP parameter vector.

        `prior` is the prior precision of every decision variable (the model's
        by default), shape (nx,).
        """
        c = self.campaign
        groups = []
        for kind, rows in zip(self.group_kind, self.group_rows):
            groups.append((np.radians(c.q[rows]).T, xyz[rows].T,
                           (keep[rows] / self._sigma(kind, options))[None, :]))
        dist = None
        if len(self.pairs):
            a, b = self.pairs[:, 0], self.pairs[:, 1]
            wd = (keep[a] & keep[b]) / options.sigma_distance_value
            dist = (np.radians(c.q[a]).T, xyz[a].T, np.radians(c.q[b]).T, xyz[b].T,
                    c.length[a][None, :], wd[None, :])
        spacing = None
        if self._spacing_idx:
            rows = np.array([i for i, *_ in self._spacing_idx])
            spacing = (c.length[rows][None, :], (keep[rows] / options.sigma_spacing)[None, :])
        parts = [C0.T] + [a for g in groups for a in g] + (list(dist) if dist else []) \
            + (list(spacing) if spacing else [])
        precision = self._prior_precision if prior is None else prior
        if self.model.prior:
            parts.append(precision[:self.nid])
        P = np.concatenate([np.asarray(p, float).reshape(-1, order="F") for p in parts])
        return {"groups": groups, "distance": dist, "spacing": spacing, "C0": C0, "P": P,
                "prior": precision}

    def evaluate(self, x, data):
        """Weighted residuals of every kind and their Jacobian in decision units.

        Returns
        -------
        res : dict
            ``point`` (n_point_rows, 2) and ``contact`` (n_contact_rows, 3) in
            campaign order, ``distance`` (n_pairs,), ``spacing`` (n_spacings,).
        J : ndarray, shape (n_residuals, nx)
            Rows: point rows (x then y), contact rows (x, y, z), the distance
            pairs, the spacings.
        """
        nid = self.nid
        d = x[:nid]
        res = {"point": np.zeros((len(self.point_rows), 2)),
               "contact": np.zeros((len(self.contact_rows), 3)),
               "distance": np.zeros(len(self.pairs)), "spacing": np.zeros(len(self.spacings))}
        J = np.zeros((self.n_residuals, self.nx))
        for k, (kind, rows, (Q, Y, W)) in enumerate(zip(self.group_kind, self.group_rows,
                                                        data["groups"])):
            m, dim = len(rows), _DIM[kind]
            ck = data["C0"][k] + x[nid + 3 * k: nid + 3 * k + 3]
            r, Jk = self._mapped(kind, m)(Q, Y, d, ck, W)
            r = r.full().T  # (m, dim)
            Jk = Jk.full().reshape(dim, m, nid + 3).transpose(1, 0, 2)
            at = self._pos[k]
            res[kind][at] = r
            base = self._row0[kind]
            for comp in range(dim):
                J[base + dim * at + comp, :nid] = Jk[:, comp, :nid]
                J[base + dim * at + comp, nid + 3 * k: nid + 3 * k + 3] = Jk[:, comp, nid:]
        if data["distance"] is not None:
            Q1, Y1, Q2, Y2, L, Wd = data["distance"]
            r, Jd = self._mapped("distance", len(self.pairs))(Q1, Y1, Q2, Y2, L, d, Wd)
            res["distance"] = r.full().ravel()
            row0 = self._row0["distance"]
            J[row0: row0 + len(self.pairs), :nid] = Jd.full().reshape(len(self.pairs), nid)
        if data["spacing"] is not None:
            Ls, Ws = (np.ravel(a) for a in data["spacing"])
            row0 = self._row0["spacing"]
            for j, (_, a, b, _) in enumerate(self._spacing_idx):
                ca_ = data["C0"][a] + x[nid + 3 * a: nid + 3 * a + 3]
                cb_ = data["C0"][b] + x[nid + 3 * b: nid + 3 * b + 3]
                diff = ca_ - cb_
                dist = np.linalg.norm(diff)
                res["spacing"][j] = Ws[j] * (Ls[j] - dist)
                u = diff / max(dist, 1e-300)
                J[row0 + j, nid + 3 * a: nid + 3 * a + 3] = -Ws[j] * u
                J[row0 + j, nid + 3 * b: nid + 3 * b + 3] = Ws[j] * u
        return res, J

    def residuals_and_jacobian(self, x, data):
        """``(point residuals (n, 2), distance residuals (n_pairs,), J)``; see :meth:`evaluate`."""
        res, J = self.evaluate(x, data)
        return res["point"], res["distance"], J

    def _mapped(self, kind, m):
        key = (kind, m)
        if key not in self._maps:
            self._maps[key] = getattr(self.rows, kind)["rj"].map(m)
        return self._maps[key]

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
        lbx = np.full(self.nx, -np.inf)
        ubx = np.full(self.nx, np.inf)
        if options.bounded:
            lo, hi = self.model.bounds()
            lbx[: self.nid] = lo / self.x_to_file
            ubx[: self.nid] = hi / self.x_to_file
        return lbx, ubx

    # -- outliers ----------------------------------------------------------------
    def _reject(self, x, xyz, keep, options, C0):
        """Rows to reject given the current solution (indices into the campaign)."""
        from scipy.special import chdtri  # chi-square inverse survival; scipy.stats imports slowly

        ones = np.ones(self.campaign.n_rows, bool)
        res, _ = self.evaluate(x, self._data(xyz, ones, options, C0))
        new = []
        # Sphere and socket rows are judged against the robust scale of their own
        # group (some sockets are seated less repeatably than others), distance
        # pairs against all pairs.
        alpha = {"point": options.outlier_alpha, "contact": options.outlier_alpha_contact}
        stats = [(np.sum(res[k][self._pos[g]] ** 2, axis=1), _DIM[k], rows[:, None], alpha[k])
                 for g, (k, rows) in enumerate(zip(self.group_kind, self.group_rows))]
        stats.append((res["distance"] ** 2, 1, self.pairs, options.outlier_alpha))
        for stat, dof, rows, a in stats:
            if len(stat) == 0:
                continue
            kept = np.all(keep[rows], axis=1)
            if kept.sum() < 5:
                continue
            robust = np.median(stat[kept]) / chdtri(dof, 0.5)
            scale = max(robust, 1.0)  # in units of the prior sigma
            bad = np.flatnonzero(kept & (stat / scale > chdtri(dof, a)))
            new += [int(i) for b in bad for i in np.atleast_1d(rows[b])]
        # Never leave a sphere or socket group with too few rows.
        out = []
        least = {"point": MIN_POINT_ROWS, "contact": MIN_CONTACT_ROWS + 1}
        remaining = {g: int(np.sum(keep[rows])) for g, rows in zip(self.groups, self.group_rows)}
        for i in sorted(new):
            kind = self.campaign.kind[i]
            if kind in least:
                g = self.campaign.group[i]
                if remaining[g] <= least[kind]:
                    continue
                remaining[g] -= 1
            out.append(i)
        return out

    # -- solve -----------------------------------------------------------------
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
            return self._solve(options, xyz, x0)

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
        scaling = {"obj_scaling_factor": 1.0 / max(1, self.n_residuals)}
        solver = self._solver({**DEFAULT_IPOPT, **scaling, **options.ipopt}, options.hessian)
        lbx, ubx = self.bounds(options)
        x = np.zeros(self.nx) if x0 is None else np.asarray(x0, float).copy()
        x = np.clip(x, lbx, ubx)
        keep = np.ones(c.n_rows, bool)
        iterations, rounds = 0, 0
        for rounds in range(1, options.max_rounds + 1):
            data = self._data(xyz, keep, options, C0)
            sol = solver(x0=x, p=data["P"], lbx=lbx, ubx=ubx)
            stats = solver.stats()
            iterations += int(stats.get("iter_count", 0))
            x = np.asarray(sol["x"]).ravel()
            if not stats["success"] or not options.reject_outliers:
                break
            new = self._reject(x, xyz, keep, options, C0)
            if not new:
                break
            keep[new] = False
        groups = evidence.prior_groups(self.model, self.names) if options.prior == "evidence" \
            else None
        precision, prior_info, shown = self._prior_precision, self._declared_prior(), None
        if groups is not None and stats["success"]:
            x, options, precision, prior_info, stats, it = self._evidence(
                solver, x, xyz, keep, options, C0, lbx, ubx, groups, stats)
            iterations += it
            if prior_info["sigma_contact_mm"] is not None:
                shown = prior_info["sigma_contact_mm"]
        data = self._data(xyz, keep, options, C0, precision)
        if options.bounded and stats["success"]:
            polished = self._polish_flat_directions(x, data, lbx, ubx)
            if polished is not None:
                sol = solver(x0=polished, p=data["P"], lbx=lbx, ubx=ubx)
                if solver.stats()["success"]:
                    stats = solver.stats()
                    iterations += int(stats.get("iter_count", 0))
                    x = np.asarray(sol["x"]).ravel()
        if shown is None and options.estimate_sigma_contact and len(self.contact_rows):
            # The contact sigma the residuals show. Above the floor it replaces it
            # for the sigma factor, the standard deviations and the verdict, which
            # then judge the fit against the arm's own scatter. The estimate itself
            # keeps the floor's weights: the prior is taken to widen with the
            # scatter (an arm k times less repeatable than the floor deviates about
            # k times more from its drawing), so it keeps the weight against the
            # contacts that was chosen on the Pandas. Re-solving with the estimated
            # sigma and a fixed prior was worse on held-out Gen3 lite rows (2.11
            # against 2.00 mm, spacing error 2.5 against 1.0 mm, 5 seeds of 70/30,
            # with the earlier 0.6 mm / 0.3 deg prior).
            shown = self._contact_sigma(x, data, keep, options.sigma_contact)
            if shown > options.sigma_contact:
                options = replace(options, sigma_contact=shown)
                data = self._data(xyz, keep, options, C0, precision)
        solve_time = time.perf_counter() - t0
        return self._result(x, data, keep, stats, options, solve_time, iterations, rounds,
                            floor_contact, shown, prior_info)

    def _declared_prior(self) -> dict | None:
        """The prior as the model declares it (``--prior fixed``, or no loop ran)."""
        if not self.model.prior:
            return None
        sds = {n: float(self.model.prior[n]) for n in self.names if n in self.model.prior}
        return {"method": "fixed", "reason": "the sds declared in the model file",
                "sd": sds, "sigma_contact_mm": None}

    def _evidence(self, solver, x, xyz, keep, options, C0, lbx, ubx, groups, stats):
        """MAP solves under the prior scales (and contact sigma) the evidence chooses.

        Returns ``(x, options, precision, info, stats, iterations)``; see
        :mod:`symcal.fit.evidence`. If a solve of the loop fails, the last solve that
        converged stands, with the widths it used (``info["converged"]`` False).
        """
        scales, sigma_c = list(groups.start), options.sigma_contact
        estimate = options.estimate_sigma_contact and len(self.contact_rows) > 0
        kept_c = np.repeat(keep[self.contact_rows], 3)
        rows_c = self._row0["contact"] + np.flatnonzero(kept_c)
        iterations, converged, history = 0, False, []
        used = (list(scales), sigma_c)
        for _ in range(evidence.MAX_ITER):
            precision = groups.precision(scales, self.x_to_file, self.nx)
            options = replace(options, sigma_contact=sigma_c)
            data = self._data(xyz, keep, options, C0, precision)
            sol = solver(x0=x, p=data["P"], lbx=lbx, ubx=ubx)
            trial = solver.stats()
            iterations += int(trial.get("iter_count", 0))
            if not trial["success"]:
                break
            stats = trial
            x = np.asarray(sol["x"]).ravel()
            res, J = self.evaluate(x, data)
            rss = float(sum(np.sum(v ** 2) for v in res.values()))
            contact = ((rows_c, res["contact"].ravel()[kept_c] * sigma_c, sigma_c)
                       if estimate else None)
            step = evidence.evidence_step(J, x, rss, precision, groups, self.x_to_file, scales,
                                          contact)
            history.append(step.log_evidence)
            new_sigma = step.sigma_contact if (estimate and step.sigma_contact) else sigma_c
            change = max(abs(a / b - 1.0) for a, b in zip([*step.scales, new_sigma],
                                                          [*scales, sigma_c]))
            gamma, used = step.gamma, (list(scales), sigma_c)
            if change < evidence.RTOL:
                converged = True
                break
            scales, sigma_c = list(step.scales), new_sigma
        scales, sigma_c = used  # what the last converged solve used
        options = replace(options, sigma_contact=sigma_c)
        precision = groups.precision(scales, self.x_to_file, self.nx)
        if not history:  # not even the first solve converged: the model's own prior stands
            precision = self._prior_precision
        unit = {"length": "mm", "angle": "deg"}
        info = {"method": "evidence",
                "reason": "the widths that make this fit's own data most probable (empirical "
                          "Bayes: the marginal likelihood, MacKay's fixed point)",
                "scale": {f"{g}_{unit[g]}": s for g, s in zip(groups.names, scales)},
                "start": {f"{g}_{unit[g]}": s for g, s in zip(groups.names, groups.start)},
                "determined": {g: float(v) for g, v in zip(groups.names, gamma)} if history else {},
                "n_parameters": {g: int(len(i)) for g, i in zip(groups.names, groups.index)},
                "iterations": len(history), "converged": converged,
                "log_evidence": history[-1] if history else None,
                "sigma_contact_mm": sigma_c if estimate else None}
        return x, options, precision, info, stats, iterations

    def _contact_sigma(self, x, data, keep, sigma) -> float:
        """The contact sigma [mm] the contact residuals show (variance-component estimate).

        ``sqrt(sum r^2 / redundancy)`` over the kept contact rows, where the
        redundancy is the sum of ``1 - h_ii`` over their residuals, ``h_ii`` the
        diagonal of the hat matrix ``J (J^T J + P)^-1 J^T`` with the prior
        precision ``P``: the share of the residual degrees of freedom that the
        contact rows hold, after the parameters, the socket centres and the
        prior have taken theirs.
        """
        res, J = self.evaluate(x, data)
        kept = np.repeat(keep[self.contact_rows], 3)
        rows = self._row0["contact"] + np.flatnonzero(kept)
        S = np.linalg.pinv(J.T @ J + np.diag(data["prior"]), rcond=1e-12, hermitian=True)
        shown = evidence.variance_component(J[rows], S, (res["contact"].ravel() * sigma)[kept])
        return sigma if shown is None else shown

    def _cost(self, x, data) -> float:
        return float(self._fun_f(x, data["P"])[0])

    def _polish_flat_directions(self, x, data, lbx, ubx):
        """Minimise exactly along directions the data barely see.

        IPOPT stops once the gradient is at its noise floor; along a direction
        whose singular value is below ``information.RANK_RTOL`` (e.g. the length
        scale of a point-only campaign) that leaves the iterate wherever it
        happened to be. A bounded line search along each such direction moves
        it to the true minimiser on the segment inside the bounds, often a
        bound (which is then flagged). Returns None when there is no such
        direction.
        """
        from scipy.optimize import minimize_scalar

        _, _, J = self.residuals_and_jacobian(x, data)
        dec = information.decompose(J)
        if dec.null.shape[1] == 0:
            return None
        x = x.copy()
        for i in range(dec.null.shape[1]):
            v = dec.null[:, i] / np.max(np.abs(dec.null[:, i]))
            with np.errstate(divide="ignore", invalid="ignore"):
                t_up = np.where(v > 0, (ubx - x) / v, np.where(v < 0, (lbx - x) / v, np.inf))
                t_lo = np.where(v > 0, (lbx - x) / v, np.where(v < 0, (ubx - x) / v, -np.inf))
            a, b = float(np.max(t_lo)), float(np.min(t_up))
            if not (np.isfinite(a) and np.isfinite(b)) or b - a <= 0:
                continue
            best = minimize_scalar(lambda t, x=x, v=v: self._cost(x + t * v, data), bounds=(a, b),
                                   method="bounded", options={"xatol": 1e-9 * (b - a)})
            if best.fun <= self._cost(x, data):
                x = np.clip(x + best.x * v, lbx, ubx)
        return x

    def _result(self, x, data, keep, stats, options, solve_time, iterations, rounds,
                floor_contact, sigma_contact_shown, prior_info=None):
        model, c = self.model, self.campaign
        nid = self.nid
        dev = x[:nid] * self.x_to_file
        lo, hi = model.bounds() if options.bounded else (np.full(nid, -np.inf), np.full(nid, np.inf))
        res_w, J = self.evaluate(x, data)
        # Covariance needs the Jacobian in file units (per mm, per deg).
        J_file = J.copy()
        J_file[:, :nid] /= self.x_to_file
        rss = float(sum(np.sum(v ** 2) for v in res_w.values()))
        kept = {"point": keep[self.point_rows], "contact": keep[self.contact_rows],
                "distance": (np.all(keep[self.pairs], axis=1) if len(self.pairs)
                             else np.zeros(0, bool)),
                "spacing": keep[self.campaign.spacing_rows]}
        kd = kept["distance"]
        m_used = (2 * int(kept["point"].sum()) + 3 * int(kept["contact"].sum())
                  + int(kd.sum()) + int(kept["spacing"].sum()))
        nuisance = np.ones(self.nx - nid, bool)
        # A parameter is at a bound when the bound, not the data, holds it:
        # within AT_BOUND_RTOL of the range, or within 5% of the range and
        # closer than 3 of its bound-free standard deviations (an interior-point
        # iterate stops short of an active bound along a flat direction).
        dist = np.minimum(dev - lo, hi - dev)
        width = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        at_bound = np.zeros(nid, bool)
        free_fig = None
        if options.bounded:
            free_fig = information.solve_figures(J_file, list(self.names),
                                              np.concatenate([np.ones(nid, bool), nuisance]),
                                              nid, rss, m_used)
            std_free = np.array([np.inf if free_fig["std"][n] is None else free_fig["std"][n]
                                 for n in self.names])
            at_bound = (dist < AT_BOUND_RTOL * width) | ((dist < 0.05 * width) & (dist < 3 * std_free))
        centres = data["C0"] + x[nid:].reshape(-1, 3)
        # Residual statistics, in mm: point rows per coordinate (x, y); contact
        # rows the 3-D distance to the socket centre (MUKCa's "consistency").
        residuals = {}
        for kind in ("point", "distance", "contact", "spacing"):
            r = res_w[kind] * self._sigma(kind, options)
            k = kept[kind]
            sq = np.sum(r ** 2, axis=1) if kind == "contact" else (
                np.mean(r ** 2, axis=1) if r.ndim == 2 else r ** 2)
            residuals[f"{kind}_rms_mm"] = float(np.sqrt(np.mean(sq[k]))) if k.any() else None
        residuals.update({
            "rows_used": int(keep.sum()),
            "rows_rejected": int((~keep).sum()),
            "rejected_lines": sorted(int(c.line[i]) for i in np.flatnonzero(~keep)),
        })
        ana = information.solve_figures(J_file, list(self.names), np.concatenate([~at_bound, nuisance]),
                                     n_identified=nid, rss=rss, n_used=m_used)
        warnings = list(ana["warnings"])
        if free_fig is not None and free_fig["rank"] < free_fig["n_parameters"]:
            warnings = list(free_fig["warnings"]) + warnings
            ana["rank_all_parameters"] = free_fig["rank"]
            ana["unidentifiable"] = free_fig["unidentifiable"]
        has_scale = bool(kd.any() or kept["spacing"].any())
        if not has_scale:
            lengths = sorted((n for n in self.names if not model.is_angle(n)),
                             key=lambda n: -abs(model.value(n)))[:2]
            kind = "contact" if len(self.contact_rows) else "point"
            warnings.insert(0, f"no distance or spacing constraint: the global length scale "
                            f"(mainly {' and '.join(lengths)}) is not identifiable from {kind} "
                            "constraints alone; the lengths are held only by the bounds"
                            + (" and the prior" if model.prior else "") if options.bounded else
                            "no distance constraint and no bounds: the length scale is free and "
                            "the solution can collapse towards zero length (the paper's Fig. 8)")
        if at_bound.any():
            warnings.append("parameters at a bound (not identified by the data; the bound "
                            "decides): " + ", ".join(np.array(self.names)[at_bound]))
        parameters = {}
        for k, name in enumerate(self.names):
            nominal = model.value(name)
            parameters[name] = {
                "nominal": nominal,
                "identified": nominal + float(dev[k]),
                "deviation": float(dev[k]),
                "std": ana["std"].get(name),
                "lower": float(lo[k]) if np.isfinite(lo[k]) else None,
                "upper": float(hi[k]) if np.isfinite(hi[k]) else None,
                "at_bound": bool(at_bound[k]),
                "unit": model.unit(name),
            }
        success = bool(stats["success"])
        if not success:
            warnings.insert(0, f"IPOPT did not converge ({stats['return_status']}): these "
                            "values are not a calibration")
        warnings += checks.campaign_warnings(model, c)
        hints = checks.likely_unit_mistakes(model, c)
        covariance = ana["covariance"]
        if hints:  # std of a campaign read in the wrong units would mislead: none at all
            for entry in parameters.values():
                entry["std"] = None
            covariance = {}
            warnings.append("standard deviations not reported: the campaign's numbers look like "
                            "a unit or column mistake (" + "; ".join(hints) + ")")
        whole = free_fig if free_fig is not None else ana
        verdict, reason = verdict_of(
            success=success, status=str(stats["return_status"]), rank=whole["rank"],
            n_free=whole["n_parameters"],
            unidentifiable=information.describe_null(whole["unidentifiable"]),
            has_scale=has_scale, bounded=options.bounded,
            sigma_factor=ana["sigma_posterior"], max_sigma_factor=options.max_sigma_factor,
            n_at_bound=int(at_bound.sum()), n_identified=nid,
            hints=hints,
            contact_sigma=((options.sigma_contact, options.max_sigma_contact, sigma_contact_shown)
                           if sigma_contact_shown is not None else None))
        return Result(
            success=success,
            status=str(stats["return_status"]),
            verdict=verdict,
            verdict_reason=reason,
            parameters=parameters,
            spheres={g: centres[k].tolist() for k, g in enumerate(self.groups)},
            residuals=residuals,
            analysis={k: v for k, v in ana.items() if k not in ("std", "warnings", "covariance")},
            covariance=covariance,
            warnings=list(dict.fromkeys(warnings)),
            solver={"iterations": iterations, "rounds": rounds, "build_time_s": self.build_time,
                    "solve_time_s": solve_time, "bounded": options.bounded,
                    "hessian": options.hessian, "compiled": self.rows.compiled,
                    "sigma_point_mm": options.sigma_point,
                    "sigma_distance_mm": options.sigma_distance_value,
                    "sigma_contact_mm": options.sigma_contact,
                    "sigma_contact_floor_mm": floor_contact,
                    "sigma_contact_estimated": sigma_contact_shown is not None,
                    "sigma_contact_data_mm": sigma_contact_shown,
                    "prior": prior_info,
                    "sigma_spacing_mm": options.sigma_spacing,
                    "max_sigma_factor": options.max_sigma_factor},
            model=model.name,
            campaign=c.source,
            x=x.tolist(),
        )


def identify(model: RobotModel, campaign: Campaign, options: SolveOptions | None = None,
             bounds: dict | None = None) -> Result:
    """Build and solve in one call: ``Identification(model, campaign, bounds).solve(options)``."""
    return Identification(model, campaign, bounds).solve(options)
