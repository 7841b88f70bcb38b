"""Tabular constrained MDPs, solved exactly and by Lagrangian primal-dual iteration.

The paper (§III, eqs. (cmdp) and (max-min problem)) poses the merge decision as

    max_pi J_R(pi)   s.t.   J_C(pi) <= eta,
    J_R(pi) = E_pi[sum_t gamma^t r(s_t, a_t)],   J_C(pi) = E_pi[sum_t gamma^t c(s_t, a_t)],

and solves it through the Lagrangian ``max_pi min_{lambda >= 0} J_R - lambda (J_C - eta)``
(docs/modelling.md#cmdp). On a small tabular CMDP all of this can be computed exactly, which is
what this package does, top to bottom (``model``, ``examples``, ``solvers``):

1. :class:`TabularCMDP` — the data ``(P, r, c, mu0, gamma, eta)``, validated;
   :func:`merge_toy_cmdp` (a seven-state caricature of the on-ramp merge) and
   :func:`random_cmdp`.
2. :func:`policy_evaluation` and :func:`occupancy` — exact values by a linear solve.
3. :func:`solve_lp` — the exact constrained optimum from the occupancy-measure
   linear programme, with the optimal multiplier ``lambda*`` read from the dual.
4. :func:`solve_mdp` / :func:`fixed_penalty` — an *unconstrained* MDP with the
   reward ``r - w c`` (policy iteration): what a fixed safety penalty buys.
5. :func:`primal_dual` — best response to ``r - lambda c`` plus projected dual
   ascent on ``lambda``, optionally with noisy cost estimates (the paper's
   imperfect dual ascent, Lemma 1 / Theorem 2).

Normalisation used throughout: the *unnormalised* discounted occupancy
``d(s, a) = sum_t gamma^t Pr(s_t = s, a_t = a)``, so ``sum d = 1 / (1 - gamma)``
and ``J_R = <r, d>``, ``J_C = <c, d>`` exactly as the paper defines them (no
``1 - gamma`` factor), and the LP's multiplier is the paper's ``lambda``.

Layer: math (numpy + scipy only).
"""

from mergelab.core.cmdp.examples import MergeToyConfig, merge_toy_cmdp, random_cmdp
from mergelab.core.cmdp.model import TabularCMDP, deterministic_policies, occupancy, policy_evaluation
from mergelab.core.cmdp.solvers import (LPSolution, PenaltySolution, PrimalDualResult, fixed_penalty, primal_dual,
                                        solve_lp, solve_mdp)

__all__ = [
    "TabularCMDP",
    "MergeToyConfig",
    "LPSolution",
    "PenaltySolution",
    "PrimalDualResult",
    "merge_toy_cmdp",
    "random_cmdp",
    "policy_evaluation",
    "occupancy",
    "solve_lp",
    "solve_mdp",
    "fixed_penalty",
    "primal_dual",
    "deterministic_policies",
]
