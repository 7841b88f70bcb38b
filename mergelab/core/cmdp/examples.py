"""Two CMDPs to learn on: a seven-state caricature of the on-ramp merge, and random instances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mergelab.core.cmdp.model import TabularCMDP
from mergelab.core.cmdp.solvers import fixed_penalty

# ------------------------------------------------------------------------ instances
MERGE_STATES = ("ramp", "zone_gap", "zone_no_gap", "lane_end", "merged", "crashed", "goal")
MERGE_ACTIONS = ("wait", "merge")


@dataclass(frozen=True)
class MergeToyConfig:
    """Numbers of :func:`merge_toy_cmdp`; rewards and costs are docs/modelling.md#reward-and-cost's.

    Attributes
    ----------
    p_gap : float
        Probability that the next merge-zone step shows a gap in the target lane.
    p_end : float
        Probability that waiting in the merge zone runs into the end of the lane.
    p_crash_gap : float
        Crash probability of merging into a gap.
    p_crash_no_gap : float
        Crash probability of forcing a merge into an occupied lane.
    p_crash_end : float
        Crash probability of a last-moment merge at the end of the lane.
    r_s, r_g : float
        Merge bonus (paid on a successful merge) and goal reward, docs/modelling.md#reward-and-cost: 5 and 10.
    r_v_wait : float
        Speed-mismatch reward of waiting in the merge zone (the paper's ``r_v`` = -0.5).
    c_a, c_occupied, c_fail, c_u : float
        Collision cost 1.0, "hard to merge" 0.1, "failing to merge" 0.2,
        "unexpected decision" 0.5 (docs/modelling.md#reward-and-cost).
    gamma : float
        Discount factor.
    eta : float
        Cost limit.
    """

    p_gap: float = 0.3
    p_end: float = 0.1
    p_crash_gap: float = 0.05
    p_crash_no_gap: float = 0.4
    p_crash_end: float = 0.4
    r_s: float = 5.0
    r_g: float = 10.0
    r_v_wait: float = -0.5
    c_a: float = 1.0
    c_occupied: float = 0.1
    c_fail: float = 0.2
    c_u: float = 0.5
    gamma: float = 0.9
    eta: float = 0.3


def merge_toy_cmdp(config: MergeToyConfig | None = None) -> TabularCMDP:
    """A seven-state caricature of the on-ramp merge (states :data:`MERGE_STATES`).

    The ego drives from the ramp into the merge zone, where each step shows a gap
    in the target lane (``zone_gap``) or not (``zone_no_gap``). ``merge`` into a
    gap is fairly safe; forcing a merge into an occupied lane is fast but risky;
    ``wait`` costs speed reward and may run into ``lane_end``, where only a risky
    last-moment merge avoids the obstacle. ``merged`` pays the goal reward and
    ends in ``goal``; ``crashed`` and ``goal`` are absorbing with zero reward and
    cost. Rewards and costs use docs/modelling.md#reward-and-cost's terms as expected values per step.

    With the defaults the reward-optimal policy forces merges (``J_C`` above the
    limit), and the constrained optimum randomises in ``zone_no_gap``.
    """
    k = config or MergeToyConfig()
    S, A = len(MERGE_STATES), len(MERGE_ACTIONS)
    ramp, gap, no_gap, end, merged, crashed, goal = range(S)
    wait, merge = range(A)
    P = np.zeros((S, A, S))
    r = np.zeros((S, A))
    c = np.zeros((S, A))

    def zone_step() -> np.ndarray:
        row = np.zeros(S)
        row[gap] = (1 - k.p_end) * k.p_gap
        row[no_gap] = (1 - k.p_end) * (1 - k.p_gap)
        row[end] = k.p_end
        return row

    def merge_attempt(p_crash: float) -> tuple[np.ndarray, float, float]:
        row = np.zeros(S)
        row[merged], row[crashed] = 1 - p_crash, p_crash
        return row, (1 - p_crash) * k.r_s, p_crash * k.c_a

    # ramp: both actions drive into the zone; a lane change on the ramp is "unexpected"
    P[ramp, :, gap], P[ramp, :, no_gap] = k.p_gap, 1 - k.p_gap
    c[ramp, merge] = k.c_u
    for s, p_crash, c_state in ((gap, k.p_crash_gap, 0.0), (no_gap, k.p_crash_no_gap, k.c_occupied)):
        P[s, wait] = zone_step()
        r[s, wait] = k.r_v_wait
        P[s, merge], r[s, merge], c_merge = merge_attempt(p_crash)
        c[s] = c_state
        c[s, merge] += c_merge
    # end of the acceleration lane: waiting hits the obstacle
    P[end, wait, crashed] = 1.0
    c[end, wait] = k.c_fail + k.c_a
    P[end, merge], r[end, merge], c_merge = merge_attempt(k.p_crash_end)
    c[end, merge] = k.c_fail + c_merge
    # merged: drive to the goal; another lane change is "unexpected"
    P[merged, :, goal] = 1.0
    r[merged] = k.r_g
    c[merged, merge] = k.c_u
    P[crashed, :, crashed] = 1.0
    P[goal, :, goal] = 1.0
    mu0 = np.zeros(S)
    mu0[ramp] = 1.0
    return TabularCMDP(P, r, c, mu0, k.gamma, k.eta, MERGE_STATES, MERGE_ACTIONS)


def random_cmdp(n_states: int, n_actions: int, seed: int, gamma: float = 0.9,
                eta_fraction: float = 0.5) -> TabularCMDP:
    """A random dense CMDP whose constraint binds.

    ``P[s, a]`` ~ Dirichlet(1), ``r, c`` ~ U[0, 1), ``mu0`` ~ Dirichlet(1). The cost
    limit is placed between the smallest achievable ``J_C`` and the ``J_C`` of the
    reward-optimal policy: ``eta = J_C^min + eta_fraction (J_C^{R-opt} - J_C^min)``.

    Parameters
    ----------
    n_states, n_actions : int
        Sizes, each >= 1.
    seed : int
        Seed of ``numpy.random.default_rng``.
    gamma : float
        Discount factor in [0, 1).
    eta_fraction : float
        Where the limit sits between the two extremes, in [0, 1].
    """
    if int(n_states) < 1 or int(n_states) != n_states:
        raise ValueError(f"n_states: expected an integer >= 1, got {n_states!r}")
    if int(n_actions) < 1 or int(n_actions) != n_actions:
        raise ValueError(f"n_actions: expected an integer >= 1, got {n_actions!r}")
    if not 0.0 <= eta_fraction <= 1.0:
        raise ValueError(f"eta_fraction: expected a value in [0, 1], got {eta_fraction!r}")
    rng = np.random.default_rng(seed)
    S, A = int(n_states), int(n_actions)
    P = rng.dirichlet(np.ones(S), size=(S, A))
    r = rng.random((S, A))
    c = rng.random((S, A))
    mu0 = rng.dirichlet(np.ones(S))
    base = TabularCMDP(P, r, c, mu0, gamma, 0.0)
    j_c_min = fixed_penalty(TabularCMDP(P, np.zeros((S, A)), c, mu0, gamma, 0.0), 1.0).j_c
    j_c_greedy = fixed_penalty(base, 0.0).j_c
    return base.with_eta(j_c_min + eta_fraction * (j_c_greedy - j_c_min))
