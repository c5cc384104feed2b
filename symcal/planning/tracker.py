"""Information blocks of tracker rows, for choosing which rows to measure (``--choose-from``).

Each candidate is one tracker row (a target at a pose): its whitened residual
rows (3, or 6 for a pose target) from the solve's compiled row functions at
the nominal model and the closed-form start of the stations and targets. The
station's frame is the nuisance of its group (6 unknowns, eliminated as the
sphere centres are); the targets' offsets on the flange are shared by every
station, so they stand beside the identified parameters (``T1.x`` ...), and a
design that leaves a target without rows is singular.
"""

from __future__ import annotations

import numpy as np

from .blocks import Blocks, prior_precision

__all__ = ["tracker_blocks"]


def tracker_blocks(model, campaign, sigma=None) -> tuple:
    """``(blocks, stations, candidate rows, forced pairs)`` of a tracker campaign, as
    :func:`symcal.planning.choose._blocks` gives them for the other kinds.

    `sigma` [mm] replaces the instrument's constant sigma ``a`` (``a + b * distance``).
    """
    from ..fit.identify import Identification
    from ..fit.options import SolveOptions
    from ..fit.tracker_layout import RESIDUAL_DIM, STATION_DIM, TARGET_DIM

    options = SolveOptions() if sigma is None else SolveOptions(sigma_tracker=float(sigma))
    if len(campaign.tracker_rows) != campaign.n_rows:
        from ..errors import InputError
        raise InputError(f"{campaign.source}: choosing takes one kind of candidate row "
                         "(tracker rows alone)")
    ident = Identification(model, campaign, compiled=True)
    tl = ident.layout.tracker
    _, J = ident.evaluate(np.zeros(ident.nx), ident._data(
        campaign.xyz, np.ones(campaign.n_rows, bool), options, np.zeros((0, 3))))
    dims = {RESIDUAL_DIM[g[0]] for g in tl.groups}
    if len(dims) > 1:
        from ..errors import InputError
        raise InputError(f"{campaign.source}: choosing takes one kind of candidate row "
                         "(tracker or tracker_pose)")
    k = dims.pop()
    n_glob = tl.station_cols[tl.stations[0]]  # deviations, then every target's offset
    n = campaign.n_rows
    A, B = np.zeros((n, k, n_glob)), np.zeros((n, k, STATION_DIM))
    group = np.zeros(n, int)
    for kind, rows, s, t, r0 in tl.groups:
        block = J[r0:r0 + k * len(rows)].reshape(len(rows), k, -1)
        js = tl.station_cols[s]
        A[rows] = block[:, :, :n_glob]
        B[rows] = block[:, :, js:js + STATION_DIM]
        group[rows] = tl.stations.index(s)
    names = list(ident.names) + [f"{t}.{c}" for t in tl.targets
                                 for c in ("x", "y", "z", "rx", "ry", "rz")[
                                     :TARGET_DIM[tl.target_kind[t]]]]
    x_to_file = np.concatenate([ident.x_to_file, np.ones(n_glob - ident.nid)])
    P = prior_precision(ident.model, list(ident.names), ident.x_to_file)
    if P is not None:
        full = np.zeros((n_glob, n_glob))
        full[:ident.nid, :ident.nid] = P
        P = full
    blk = Blocks(A, B, group, np.zeros((0, n_glob)), len(tl.stations), names, x_to_file,
                 prior=P)
    return blk, list(tl.stations), np.arange(n), np.zeros(0, bool)
