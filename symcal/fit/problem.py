"""Problem assembly: the identification NLP built once from the mapped row functions.

Decision variables are the deviations of the identified parameters (lengths
in mm, angles in mrad, so that all are of order 0.1-10) and the offsets of
the sphere or socket centres from their initial guess (mm). Every datum
enters as an NLP parameter (see :mod:`symcal.fit.layout`). Observations of
one kind are evaluated through ``Function.map``, so memory grows linearly
with the number of rows.

The objective is ``0.5 * sum(w_i^2 r_i^2)`` with ``w_i = 1 / sigma_kind`` for a
kept row and 0 for a rejected one, plus the model's Gaussian prior on the
deviations (its precision is a parameter too) and the spacings' residuals.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._interrupt import Interruptible
from ..measurements.centres import _DIM
from .layout import Layout

__all__ = ["Problem", "prior_precision"]


def prior_precision(model, names, x_to_file, nx) -> np.ndarray:
    """The model's prior precision of each decision variable (0: no prior), shape (nx,)."""
    out = np.zeros(nx)
    if model.prior:
        sd = np.array([model.prior.get(nm, np.inf) for nm in names])
        out[:len(names)] = (x_to_file / sd) ** 2
    return out


class Problem:
    """The NLP of one model and one campaign structure: objective, gradient, Hessians.

    Parameters
    ----------
    model : RobotModel
    layout : Layout
    rows : RowFunctions
    x_to_file : ndarray
        Decision units -> file units [mm, deg] of the deviations.
    """

    def __init__(self, model, layout: Layout, rows, x_to_file):
        self.model, self.layout, self.rows, self.x_to_file = model, layout, rows, x_to_file
        self.nid, self.nx = layout.nid, layout.nx
        self._maps = {}
        self._solvers = {}
        self._last = None
        self._build()

    # -- symbols ----------------------------------------------------------------
    def _symbols(self):
        """Decision vector, NLP parameters and the mapped calls that use them."""
        n, nid, lay = self.model.n_joints, self.nid, self.layout
        G = len(lay.groups)
        x = ca.MX.sym("x", self.nx)
        d = x[:nid]
        pars = []

        def par(name, rows, cols):
            sym = ca.MX.sym(name, rows, cols)
            pars.append(sym)
            return sym

        C0 = par("C0", 3, G)
        calls = []  # (kind, mapped inputs, centre index or None, count)
        for k, (kind, rows) in enumerate(zip(lay.group_kind, lay.group_rows)):
            m = len(rows)
            ins = [par(f"Q{k}", n, m), par(f"Y{k}", 3, m), d, C0[:, k] + x[nid + 3 * k: nid + 3 * k + 3],
                   par(f"W{k}", 1, m)]
            calls.append((kind, ins, k, m))
        Nd = len(lay.pairs)
        if Nd:
            ins = [par("Q1", n, Nd), par("Y1", 3, Nd), par("Q2", n, Nd), par("Y2", 3, Nd),
                   par("L", 1, Nd), d, par("Wd", 1, Nd)]
            calls.append(("distance", ins, None, Nd))
        Ns = len(lay.spacing_idx)
        spacing = None
        if Ns:
            Ls, Ws = par("Ls", 1, Ns), par("Ws", 1, Ns)
            centre = [C0[:, k] + x[nid + 3 * k: nid + 3 * k + 3] for k in range(G)]
            r_spacing = ca.vertcat(*[Ws[j] * (Ls[j] - ca.norm_2(centre[a] - centre[b]))
                                     for j, (_, a, b, _) in enumerate(lay.spacing_idx)])
            spacing = (r_spacing, ca.jacobian(r_spacing, x))
        calls += self._tracker_calls(x, d, par)
        #: The prior precision enters the NLP as a parameter, so that the prior
        #: scales chosen by the evidence (:mod:`symcal.fit.prior`) only change
        #: parameter values.
        w2 = par("Wp", nid, 1) if self.model.prior else None
        return x, d, ca.vertcat(*[ca.vec(s) for s in pars]), calls, spacing, w2

    def _tracker_calls(self, x, d, par) -> list:
        """The mapped calls of the tracker groups: ``(kind, inputs, local columns, m)``; the
        start (stations, targets) and every group's data are parameters."""
        tl, n = self.layout.tracker, self.model.n_joints
        if not tl.groups:
            return []
        TS, TO = par("TS", 12, len(tl.stations)), par("TO", tl.n_target_cols, 1)
        TR = par("TR", 9, len(tl.pose_targets))
        calls = []
        for k, (kind, rows, s, t, _) in enumerate(tl.groups):
            m, pose = len(rows), kind == "tracker_pose"
            jt, js = tl.target_cols[t], tl.station_cols[s]
            nt = 6 if pose else 3
            o = TO[jt - tl.col0: jt - tl.col0 + nt] + x[jt:jt + nt]
            Q, Y = par(f"TQ{k}", n, m), par(f"TY{k}", 12 if pose else 3, m)
            W = par(f"TW{k}", 2 if pose else 1, m)
            S0 = TS[:, tl.stations.index(s)]
            extra = [TR[:, tl.pose_targets.index(t)]] if pose else []
            calls.append((kind, [Q, Y, d, o, x[js:js + 6], S0, *extra, W], tl.local_cols(s, t),
                          m))
        return calls

    def _summed(self, kind, key, ins, m):
        f = getattr(self.rows, kind)[key] if key != "fgh_exact" else self.rows.exact(kind)
        return f.map(m, [False] * f.n_in(), [True] * f.n_out())(*ins)

    def _assemble(self, key, x, d, calls, spacing, w2):
        """Sum the mapped row outputs into f, the gradient and (``fgh*``) the Hessian."""
        nid, nx, G = self.nid, self.nx, len(self.layout.groups)
        f_tot, g_d, H_dd = 0, ca.MX.zeros(nid), ca.MX.zeros(nid, nid)
        g_c, H_dc, H_cc = [], [], []
        g_t, H_t = ca.MX.zeros(nx), ca.MX.zeros(nx, nx)  # the tracker groups', scattered
        for kind, ins, k, m in calls:
            out = self._summed(kind, key, ins, m)
            out = list(out) if isinstance(out, (list, tuple)) else [out]
            f_tot = f_tot + out[0]
            if isinstance(k, np.ndarray):  # a tracker group: its target's and station's columns
                E = ca.DM(ca.Sparsity.triplet(nx, nid + len(k), np.r_[np.arange(nid), k].tolist(),
                                              list(range(nid + len(k)))), 1.0)
                if len(out) > 1:
                    g_t = g_t + ca.mtimes(E, out[1])
                if len(out) > 2:
                    H_t = H_t + ca.mtimes([E, out[2], E.T])
                continue
            if len(out) > 1:
                g_d += out[1][:nid]
                if k is not None:
                    g_c.append(out[1][nid:])
            if len(out) > 2:
                H_dd += out[2][:nid, :nid]
                if k is not None:
                    H_dc.append(out[2][:nid, nid:])
                    H_cc.append(out[2][nid:, nid:])
        n_t = nx - nid - 3 * G
        grad = ca.vertcat(g_d, *g_c, ca.MX.zeros(n_t)) + g_t if key != "f" else None
        if w2 is not None:  # the model's Gaussian prior on the deviations
            f_tot = f_tot + 0.5 * ca.dot(w2, d * d)
            if key != "f":
                grad = grad + ca.vertcat(w2 * d, ca.DM.zeros(nx - nid))
        if spacing is not None:
            r_spacing, J_spacing = spacing
            f_tot = f_tot + 0.5 * ca.sumsqr(r_spacing)
            if key != "f":
                grad = grad + ca.mtimes(J_spacing.T, r_spacing)
        if not key.startswith("fgh"):
            return f_tot, grad, None
        # Robot block, robot-centre blocks, block-diagonal centre blocks.
        blocks = [[H_dd] + H_dc] + [[H_dc[k].T] + [H_cc[k] if j == k else ca.MX(3, 3)
                                                   for j in range(G)] for k in range(G)]
        H = ca.diagcat(ca.blockcat(blocks), ca.MX(n_t, n_t)) + H_t
        if spacing is not None:  # couples the two centres of every spacing
            H = H + ca.mtimes(spacing[1].T, spacing[1])
        if w2 is not None:
            H = H + ca.diag(ca.vertcat(w2, ca.DM.zeros(nx - nid)))
        return f_tot, grad, H

    def _build(self):
        """The NLP's functions; the Hessians are built on first use."""
        x, d, P, calls, spacing, w2 = self._symbols()
        f, _, _ = self._assemble("f", x, d, calls, spacing, w2)
        _, grad, _ = self._assemble("fg", x, d, calls, spacing, w2)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", 0)
        self._fun_f = ca.Function("nlp", [x, P], [f, ca.MX(0, 1)], ["x", "p"], ["f", "g"])
        self._fun_grad = ca.Function("nlp_grad_f", [x, P], [f, grad], ["x", "p"], ["f", "grad"])
        self._jac_g = ca.Function("nlp_jac_g", [x, P], [ca.MX(0, 1), ca.MX(0, self.nx)],
                                  ["x", "p"], ["g", "jac_g"])
        self._hess, self._hess_built = {}, {}
        for key, name in (("fgh", "gauss-newton"), ("fgh_exact", "exact")):
            self._hess[name] = (lambda key=key: ca.Function(
                "nlp_hess_l", [x, P, lam_f, lam_g],
                [ca.triu(lam_f * self._assemble(key, x, d, calls, spacing, w2)[2])],
                ["x", "p", "lam_f", "lam_g"], ["hess"]))

    def solver(self, ipopt: dict, hessian: str):
        """IPOPT on this NLP with the given options, built once per option set."""
        key = (hessian, tuple(sorted((k, repr(v)) for k, v in ipopt.items())))
        if key not in self._solvers:
            if hessian not in self._hess_built:
                self._hess_built[hessian] = self._hess[hessian]()
            hess = self._hess_built[hessian]
            opts = {"ipopt": ipopt, "print_time": False, "error_on_fail": False,
                    "grad_f": self._fun_grad, "hess_lag": hess, "jac_g": self._jac_g}
            # Ctrl-C inside IPOPT: CasADi swallows it; Interruptible raises it after
            self._solvers[key] = Interruptible(ca.nlpsol("symcal_identification", "ipopt",
                                                         self._fun_f, opts))
        return self._solvers[key]

    def cost(self, x, data) -> float:
        return float(self._fun_f(x, data["P"])[0])

    def bounds(self, bounded: bool):
        """Bounds on the decision vector (deviations scaled, sphere offsets free)."""
        lbx = np.full(self.nx, -np.inf)
        ubx = np.full(self.nx, np.inf)
        if bounded:
            lo, hi = self.model.bounds()
            lbx[: self.nid] = lo / self.x_to_file
            ubx[: self.nid] = hi / self.x_to_file
        return lbx, ubx

    # -- numbers ----------------------------------------------------------------
    def _mapped(self, kind, m):
        key = (kind, m)
        if key not in self._maps:
            self._maps[key] = getattr(self.rows, kind)["rj"].map(m)
        return self._maps[key]

    def evaluate(self, x, data):
        """Weighted residuals of every kind and their Jacobian in decision units (the last
        evaluation is remembered: the robust rounds, the evidence, the polish and the
        summary ask at the same point; the data are all in ``data["P"]``).

        Returns
        -------
        res : dict
            ``point`` (n_point_rows, 2) and ``contact`` (n_contact_rows, 3) in
            campaign order, ``distance`` (n_pairs,), ``spacing`` (n_spacings,).
        J : ndarray, shape (n_residuals, nx)
            Rows: point rows (x then y), contact rows (x, y, z), the distance
            pairs, the spacings, the tracker groups.
        """
        x = np.asarray(x, float)
        key = (x.tobytes(), np.asarray(data["P"]).tobytes())
        if self._last is None or self._last[0] != key:
            self._last = (key, self._evaluate(x, data))
        res, J = self._last[1]
        return {k: np.array(v, copy=True) for k, v in res.items()}, J.copy()

    def _evaluate(self, x, data):
        nid, lay = self.nid, self.layout
        d = x[:nid]
        res = {"point": np.zeros((len(lay.point_rows), 2)),
               "contact": np.zeros((len(lay.contact_rows), 3)),
               "distance": np.zeros(len(lay.pairs)), "spacing": np.zeros(len(lay.spacings))}
        J = np.zeros((lay.n_residuals, self.nx))
        for k, (kind, rows, (Q, Y, W)) in enumerate(zip(lay.group_kind, lay.group_rows,
                                                        data["groups"])):
            m, dim = len(rows), _DIM[kind]
            ck = data["C0"][k] + x[nid + 3 * k: nid + 3 * k + 3]
            r, Jk = self._mapped(kind, m)(Q, Y, d, ck, W)
            r = r.full().T  # (m, dim)
            Jk = Jk.full().reshape(dim, m, nid + 3).transpose(1, 0, 2)
            at = lay.pos[k]
            res[kind][at] = r
            base = lay.row0[kind]
            for comp in range(dim):
                J[base + dim * at + comp, :nid] = Jk[:, comp, :nid]
                J[base + dim * at + comp, nid + 3 * k: nid + 3 * k + 3] = Jk[:, comp, nid:]
        if data["distance"] is not None:
            Q1, Y1, Q2, Y2, L, Wd = data["distance"]
            r, Jd = self._mapped("distance", len(lay.pairs))(Q1, Y1, Q2, Y2, L, d, Wd)
            res["distance"] = r.full().ravel()
            row0 = lay.row0["distance"]
            J[row0: row0 + len(lay.pairs), :nid] = Jd.full().reshape(len(lay.pairs), nid)
        if data["spacing"] is not None:
            self._spacing_rows(x, data, res, J)
        if data.get("tracker") is not None:
            res["tracker"] = self._tracker_rows(x, data, J)
        return res, J

    def _tracker_rows(self, x, data, J) -> np.ndarray:
        """The tracker groups' weighted residuals (stacked) and their Jacobian rows, in place."""
        nid, tl = self.nid, self.layout.tracker
        (TS, TO, TR), groups = data["tracker"]
        out = np.zeros(tl.n_residuals)
        for (kind, rows, s, t, r0), (Q, Y, W) in zip(tl.groups, groups):
            m, k = len(rows), 6 if kind == "tracker_pose" else 3
            jt, js, cols = tl.target_cols[t], tl.station_cols[s], tl.local_cols(s, t)
            o = TO[jt - tl.col0: jt - tl.col0 + k] + x[jt:jt + k]
            extra = [TR[:, tl.pose_targets.index(t)]] if kind == "tracker_pose" else []
            r, Jk = self._mapped(kind, m)(Q, Y, x[:nid], o, x[js:js + 6],
                                          TS[:, tl.stations.index(s)], *extra, W)
            out[r0 - tl.row0: r0 - tl.row0 + k * m] = r.full().T.ravel()
            Jk = Jk.full().reshape(k, m, -1).transpose(1, 0, 2).reshape(k * m, -1)
            J[r0:r0 + k * m, :nid] = Jk[:, :nid]
            J[r0:r0 + k * m, cols] = Jk[:, nid:]
        return out

    def _spacing_rows(self, x, data, res, J):
        """The spacings' residuals and Jacobian rows, in place."""
        nid, lay = self.nid, self.layout
        Ls, Ws = (np.ravel(a) for a in data["spacing"])
        row0 = lay.row0["spacing"]
        for j, (_, a, b, _) in enumerate(lay.spacing_idx):
            ca_ = data["C0"][a] + x[nid + 3 * a: nid + 3 * a + 3]
            cb_ = data["C0"][b] + x[nid + 3 * b: nid + 3 * b + 3]
            diff = ca_ - cb_
            dist = np.linalg.norm(diff)
            res["spacing"][j] = Ws[j] * (Ls[j] - dist)
            u = diff / max(dist, 1e-300)
            J[row0 + j, nid + 3 * a: nid + 3 * a + 3] = -Ws[j] * u
            J[row0 + j, nid + 3 * b: nid + 3 * b + 3] = Ws[j] * u
