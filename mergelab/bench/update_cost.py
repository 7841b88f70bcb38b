"""What one SACD update must compute, and how close the update comes to it (``mergelab bench train``).

The **passes** the algorithm needs on a batch of ``B`` transitions, for ``K`` networks of the
same shape (the policy, the twin critics and, constrained, the cost critic; ``K = 4``):

* forward on the next states ``s'``: the policy and the ``K - 1`` target critics (the soft
  value ``V(s')`` and the cost value ``V_c(s')``);
* forward on the states ``s``: the policy and the ``K - 1`` critics;
* backward through those ``K`` networks: every layer's weight gradient, and every layer's
  input gradient but the first layer's (nothing upstream of the observation learns).

Their FLOP count follows from the layer shapes (a ``(B, m) x (m, n)`` product is ``2 B m n``
FLOP). The **compute bound** is that count at the matrix-product throughput of the machine,
measured in the same run with a square ``256 x 256 x 256`` product on the same threads:
the time the update would take if its every product ran as fast as a large square one and
nothing else (activations, softmaxes, Adam, the target update, Python) cost anything.

With one torch thread the ratios use the CPU time of that thread (``time.thread_time``) for the
update and for the products alike, so that other processes sharing the cores do not count;
with more threads (whose work that clock would miss) they use wall time. The wall times are
reported beside them.
"""

from __future__ import annotations

import copy
import itertools
import time

import numpy as np
import torch


def update_passes(obs_dim: int, n_actions: int, hidden: tuple[int, ...], batch: int,
                  constrained: bool = True) -> list[tuple[str, float]]:
    """``[(pass, FLOP)]`` of one SACD update (see the module docstring)."""
    dims = [obs_dim, *hidden, n_actions]
    layers = list(itertools.pairwise(dims))
    forward = 2.0 * batch * sum(m * n for m, n in layers)
    backward = forward + 2.0 * batch * sum(m * n for m, n in layers[1:])
    k = 4 if constrained else 3
    critics = "Q1, Q2, Qc" if constrained else "Q1, Q2"
    return [(f"forward on s': pi, target {critics}", k * forward),
            (f"forward on s: pi, {critics}", k * forward),
            (f"backward on s: pi, {critics}", k * backward)]


def matmul_seconds(n: int = 256, repeats: int = 10, clock=time.thread_time) -> float:
    """Seconds per ``n x n x n`` float32 matrix product (the mean of ``repeats``, after one)."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    torch.mm(a, b)
    t0 = clock()
    for _ in range(repeats):
        torch.mm(a, b)
    return (clock() - t0) / repeats


def time_updates(agent, buffer, batch_size: int, updates: int, block: int = 5) -> dict:
    """Median seconds of the reference and the fused update (thread CPU time with one torch thread,
    else wall time; wall time also as ``*_wall``), and of a ``256^3`` product (the same clock).

    The reference update (``agent``) and the fused one (a copy of it) take turns on the same
    batches, which of them goes first alternating; after every ``block`` pairs a run of matrix
    products is timed. Machine load so affects the three alike; ``agent`` ends as it started
    but for its reference updates.
    """
    was = agent.config.fused_update
    fused = copy.deepcopy(agent)
    fused.config.fused_update = True
    agent.config.fused_update = False
    times: dict[str, list[float]] = {k: [] for k in ("reference", "fused", "reference_wall", "fused_wall",
                                                     "matmul")}
    pair = (("reference", agent), ("fused", fused))
    clock = time.thread_time if torch.get_num_threads() == 1 else time.perf_counter
    try:
        for i in range(-block, updates):  # the first block settles allocations and caches
            batch = buffer.sample(batch_size)
            for name, ag in pair if i % 2 else pair[::-1]:
                w0, c0 = time.perf_counter(), clock()
                ag.update(batch)
                if i >= 0:
                    times[name].append(clock() - c0)
                    times[name + "_wall"].append(time.perf_counter() - w0)
            if i >= 0 and (i + 1) % block == 0:
                times["matmul"].append(matmul_seconds(repeats=20, clock=clock))
    finally:
        agent.config.fused_update = was
    return {k: float(np.median(v)) for k, v in times.items() if v} | {
        f"{k}_p95": float(np.percentile(times[k], 95)) for k in ("reference_wall", "fused_wall")}


def compute_bound(agent, batch_size: int, timing: dict) -> dict:
    """The passes, their FLOP, the matrix-product throughput and each update's ratio to the bound."""
    hidden = tuple(agent.config.hidden_sizes)
    passes = update_passes(agent.obs_dim, agent.n_actions, hidden, batch_size, agent.config.constrained)
    flop = sum(f for _, f in passes)
    rate = 2.0 * 256**3 / timing["matmul"]
    bound = flop / rate
    return {"passes": passes, "flop": flop, "matmul_flops": rate, "bound_s": bound,
            "reference_ratio": timing["reference"] / bound, "fused_ratio": timing["fused"] / bound}
