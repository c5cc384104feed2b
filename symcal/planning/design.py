"""Optimal design of a point + distance campaign with the sphere centres as nuisance.

Information
-----------
A point candidate ``i`` of sphere ``g`` contributes two whitened residual
rows ``[A_i  B_i]`` (robot parameters, sphere centre); a pair candidate ``j``
one row ``a_j`` (robot parameters only). With weights ``w`` and ``v`` the
information on the robot parameters, the sphere centres estimated too, is the
Schur complement

    S(w, v) = sum_j v_j a_j^T a_j + sum_g (M_g11 - M_g12 M_g22^-1 M_g21),
    M_g = sum_{i in g} w_i [A_i B_i]^T [A_i B_i].

``S`` is matrix-concave in ``(w, v)``. Its derivative along ``w_i`` is
``C_i^T C_i`` with ``C_i = A_i - B_i M_g22^-1 M_g21`` (the candidate's rows
with its sphere eliminated), so every criterion's gradient is one batched
contraction. Adding candidate ``i`` to a design changes ``S`` by the rank-2
term ``C_i^T (I + B_i M_g22^-1 B_i^T)^-1 C_i``; removing it by
``-C_i^T (I - B_i M_g22^-1 B_i^T)^-1 C_i``: the exchange works with these
low-rank updates and never rebuilds ``S``.

Criteria (all maximised)
------------------------
``ds``: log det S. ``a``: -trace(S^-1). ``task``: -mean over task poses of
the predicted tool-position variance, -trace(Q S^-1). ``e``: lambda_min(S).

Relaxation and bound
--------------------
The continuous problem (0 <= w <= 1, sum w = N, 0 <= v <= 1, sum v = P) is
concave. It is solved by Frank-Wolfe with exact line search in numpy (the
linear oracle is a top-N selection), then polished with cvxpy (Clarabel, SCS
as fallback) on the support plus the candidates with the largest gradients,
in the LMI form ``max log det(sum_j v_j a_j^T a_j + sum_g T_g)`` s.t.
``[[M_g11 - T_g, M_g12], [M_g21, M_g22]] >= 0``. Whatever solved it, the bound
``f* <= f(w) + max_{u feasible} grad f(w) . (u - w)`` (concavity: the
supporting hyperplane, i.e. the Frank-Wolfe duality gap) is recomputed in
numpy over *all* candidates, so it is certified independently of the solver.
"""


from .blocks import (CRITERIA, Blocks, blocks_from_campaign,  # noqa: F401
                     contact_blocks_from_campaign, gauge_task_matrix, prior_precision,
                     task_matrix)
from .core import (Design, _chol, _finish, criterion_value, design, eliminated,  # noqa: F401
                   gradient, mask)
from .exchange import (Rules, _lowrank, _pair_gain, _rank_update_gain, exchange,  # noqa: F401
                       exchange_from_scratch, greedy, round_design)
from .relax import certified_bound, relax  # noqa: F401

__all__ = ["Blocks", "blocks_from_campaign", "contact_blocks_from_campaign", "task_matrix", "gauge_task_matrix", "Design",
           "CRITERIA", "criterion_value", "design", "gradient", "relax", "certified_bound",
           "Rules", "round_design", "exchange", "exchange_from_scratch", "greedy"]
