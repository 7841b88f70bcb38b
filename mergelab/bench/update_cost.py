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


def matmul_seconds(n: int = 256, repeats: int = 10, clock=time.thread_time, dtype=torch.float32) -> float:
    """Seconds per ``n x n x n`` matrix product in ``dtype`` (the mean of ``repeats``, after one)."""
    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    torch.mm(a, b)
    t0 = clock()
    for _ in range(repeats):
        torch.mm(a, b)
    return (clock() - t0) / repeats


def bfloat16_is_faster(n: int = 256, repeats: int = 20) -> bool:
    """Whether this CPU multiplies an ``n x n x n`` product at least 1.25 times faster in bfloat16 than in
    float32 (:func:`matmul_seconds`): true where it has bfloat16 instructions (AVX512-BF16, AMX), false where
    bfloat16 is emulated and a bfloat16 update (``SACDConfig.update_precision``) would only get slower."""
    return matmul_seconds(n, repeats, dtype=torch.bfloat16) < 0.8 * matmul_seconds(n, repeats)


def time_updates(agent, buffer, batch_size: int, updates: int, block: int = 5) -> dict:
    """Median seconds of ``agent.update`` (thread CPU time with one torch thread, else wall time;
    wall time also as ``update_wall``, with its 95th percentile) and of a ``256^3`` product (the same
    clock).

    After every ``block`` updates a run of matrix products is timed, so that machine load affects
    both alike. The first ``block`` updates settle allocations and caches and are not timed.
    """
    times: dict[str, list[float]] = {k: [] for k in ("update", "update_wall", "matmul")}
    clock = time.thread_time if torch.get_num_threads() == 1 else time.perf_counter
    for i in range(-block, updates):
        batch = buffer.sample(batch_size)
        w0, c0 = time.perf_counter(), clock()
        agent.update(batch)
        if i >= 0:
            times["update"].append(clock() - c0)
            times["update_wall"].append(time.perf_counter() - w0)
        if i >= 0 and (i + 1) % block == 0:
            times["matmul"].append(matmul_seconds(repeats=20, clock=clock))
    return {k: float(np.median(v)) for k, v in times.items() if v} | {
        "update_wall_p95": float(np.percentile(times["update_wall"], 95))}


def compute_bound(agent, batch_size: int, timing: dict) -> dict:
    """The passes, their FLOP, the matrix-product throughput and the update's ratio to the bound."""
    hidden = tuple(agent.config.hidden_sizes)
    passes = update_passes(agent.obs_dim, agent.n_actions, hidden, batch_size, agent.config.constrained)
    flop = sum(f for _, f in passes)
    rate = 2.0 * 256**3 / timing["matmul"]
    bound = flop / rate
    return {"passes": passes, "flop": flop, "matmul_flops": rate, "bound_s": bound,
            "ratio": timing["update"] / bound}
