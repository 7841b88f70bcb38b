"""Replay buffer of n-step transitions with float costs (paper §V-A, Algorithm 2 line 9).

Every environment step ``(s_t, a_t, r_t, c_t, s_{t+1})`` enters a short queue of
the last ``n`` steps. When the queue is full, its oldest step becomes one stored
*n-step transition*

.. math::

    R^{(m)}_t = \\sum_{k=0}^{m-1} \\gamma^k r_{t+k}, \\qquad
    C^{(m)}_t = \\sum_{k=0}^{m-1} \\gamma^k c_{t+k}, \\qquad
    s' = s_{t+m}, \\qquad \\text{discount} = \\gamma^m,

with ``m = n``. When the episode ends, the steps still queued are flushed as
shorter windows (``m < n``), each summed up to the last step of the episode.
A window never crosses an episode boundary.

Terminated and truncated endings are kept apart. ``done = 1`` only when the
episode *terminated* (collision, goal) inside the window: the target then stops
there. A *truncated* episode (the 30 s time limit) was cut off, not finished, so
its windows keep ``done = 0`` and the learner bootstraps from ``s_{t+m}``.

Each transition also carries the cost limit ``eta`` that was in force when its
first step was taken (one per episode: it depends on the user's risk preference
and the episode's traffic density). A constrained learner compares its cost
estimate with the ``eta`` of the very transitions it samples, so a buffer that
mixes episodes of different densities (or users) holds each limit with the
data it applies to.

Two things the authors' code got wrong and this buffer gets right: costs are
``float32`` (their buffer cast costs to ``uint8``, turning every shaping cost
0.1 / 0.2 / 0.5 into 0), and the bootstrap factor is ``gamma**m`` per transition
(theirs multiplied the bootstrap of an n-step target by ``gamma``).
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass

import numpy as np
import torch

from mergelab.core.checks import check_integer, check_number


@dataclass
class Batch:
    """A minibatch of n-step transitions, as torch tensors (first dimension = batch).

    Attributes
    ----------
    obs : torch.Tensor
        ``(B, obs_dim)`` float32, the state ``s_t`` the window starts in.
    actions : torch.Tensor
        ``(B,)`` int64, the action executed in ``s_t`` (the shield's, when one is used).
    rewards : torch.Tensor
        ``(B,)`` float32, ``R^(m) = sum_{k<m} gamma^k r_{t+k}``.
    costs : torch.Tensor
        ``(B,)`` float32, ``C^(m) = sum_{k<m} gamma^k c_{t+k}``.
    next_obs : torch.Tensor
        ``(B, obs_dim)`` float32, ``s_{t+m}``, the state to bootstrap from.
    discounts : torch.Tensor
        ``(B,)`` float32, ``gamma**m``.
    dones : torch.Tensor
        ``(B,)`` float32, 1.0 if the episode terminated inside the window (no bootstrap).
    etas : torch.Tensor
        ``(B,)`` float32, the cost limit in force when the window started.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    costs: torch.Tensor
    next_obs: torch.Tensor
    discounts: torch.Tensor
    dones: torch.Tensor
    etas: torch.Tensor

    def __len__(self) -> int:
        return int(self.actions.shape[0])


class NStepReplayBuffer:
    """Circular replay buffer of n-step transitions.

    Parameters
    ----------
    capacity : int
        Number of stored transitions before the oldest is overwritten (docs/modelling.md#sacd: 1e5).
    obs_dim : int
        Length of the flat float observation.
    n : int
        Steps per transition (1 for SACD-λ, 3 for SACD-λ-TM).
    gamma : float
        Discount factor in [0, 1].
    seed : int
        Seed of the sampling generator (its state is part of :meth:`state_dict`).
    """

    _ARRAYS = ("obs", "actions", "rewards", "costs", "next_obs", "discounts", "dones", "etas")

    def __init__(self, capacity: int, obs_dim: int, n: int = 1, gamma: float = 0.99, seed: int = 0):
        self.capacity = check_integer("capacity", capacity, 1)
        self.obs_dim = check_integer("obs_dim", obs_dim, 1)
        self.n = check_integer("n", n, 1)
        self.gamma = check_number("gamma", gamma, 0.0, 1.0)
        self.obs = np.zeros((self.capacity, self.obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((self.capacity, self.obs_dim), dtype=np.float32)
        self.actions = np.zeros(self.capacity, dtype=np.int64)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.costs = np.zeros(self.capacity, dtype=np.float32)
        self.discounts = np.zeros(self.capacity, dtype=np.float32)
        self.dones = np.zeros(self.capacity, dtype=np.float32)
        self.etas = np.zeros(self.capacity, dtype=np.float32)
        self.size = 0
        self._next = 0  # slot the next transition is written to
        # the last < n steps of the running episode: (obs, action, reward, cost, eta)
        self._pending: deque[tuple[np.ndarray, int, float, float, float]] = deque()
        self._rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return self.size

    # ------------------------------------------------------------------ adding
    def add(
        self,
        obs: np.ndarray,
        action: int,
        reward: float,
        cost: float,
        next_obs: np.ndarray,
        terminated: bool,
        truncated: bool,
        eta: float = 0.0,
    ) -> int:
        """Record one environment step; return how many transitions were stored by it.

        Parameters
        ----------
        obs, next_obs : numpy.ndarray
            ``s_t`` and ``s_{t+1}``, each of length ``obs_dim``. At a truncation,
            ``next_obs`` is the real last observation (gymnasium's convention), not a reset.
        action : int
            The executed action.
        reward, cost : float
            ``r_t`` and ``c_t`` (``info["cost"]``), finite floats.
        terminated, truncated : bool
            gymnasium's episode-end flags for this step.
        eta : float
            The cost limit in force for this step (read by constrained learners only).

        Returns
        -------
        int
            0 while the window is filling, 1 per completed window, and at episode
            end 1 + the number of flushed shorter windows.
        """
        obs = self._check_obs("obs", obs)
        next_obs = self._check_obs("next_obs", next_obs)
        check_integer("action", action, 0, expected="a non-negative integer")
        for name, value in (("reward", reward), ("cost", cost), ("eta", eta)):
            if not np.isfinite(value):
                raise ValueError(f"{name}={value!r} must be a finite float")
        self._pending.append((obs, int(action), float(reward), float(cost), float(eta)))
        stored = 0
        if len(self._pending) == self.n:
            self._store_window(next_obs, bool(terminated))
            self._pending.popleft()
            stored += 1
        if terminated or truncated:
            while self._pending:  # flush the shorter windows of the episode's tail
                self._store_window(next_obs, bool(terminated))
                self._pending.popleft()
                stored += 1
        return stored

    def end_episode(self, next_obs: np.ndarray, terminated: bool = False) -> int:
        """Flush the queued steps when an episode is abandoned without an end flag.

        Normally not needed: :meth:`add` flushes when ``terminated or truncated``.
        Use it if the caller resets the environment mid-episode; ``next_obs`` is
        the last observation, bootstrapped from unless ``terminated``.
        """
        next_obs = self._check_obs("next_obs", next_obs)
        stored = 0
        while self._pending:
            self._store_window(next_obs, bool(terminated))
            self._pending.popleft()
            stored += 1
        return stored

    def _store_window(self, next_obs: np.ndarray, terminated: bool) -> None:
        """Store the window that starts at the oldest queued step and ends now."""
        m = len(self._pending)
        ret = sum(self.gamma**k * step[2] for k, step in enumerate(self._pending))
        cst = sum(self.gamma**k * step[3] for k, step in enumerate(self._pending))
        obs, action = self._pending[0][0], self._pending[0][1]
        i = self._next
        self.obs[i] = obs
        self.actions[i] = action
        self.rewards[i] = ret  # summed in float64, stored as float32
        self.costs[i] = cst
        self.next_obs[i] = next_obs
        self.discounts[i] = self.gamma**m
        self.dones[i] = 1.0 if terminated else 0.0
        self.etas[i] = self._pending[0][4]
        self._next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def _check_obs(self, name: str, value) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float32).reshape(-1)
        if arr.shape != (self.obs_dim,):
            raise ValueError(f"{name} has shape {np.shape(value)}; expected ({self.obs_dim},)")
        return arr.copy()

    # ---------------------------------------------------------------- sampling
    def sample(self, batch_size: int, device: str | torch.device = "cpu") -> Batch:
        """Draw ``batch_size`` stored transitions uniformly, with replacement."""
        batch_size = check_integer("batch_size", batch_size, 1)
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer (size=0)")
        idx = self._rng.integers(0, self.size, size=batch_size)
        return self.batch_at(idx, device)

    def batch_at(self, idx: np.ndarray, device: str | torch.device = "cpu") -> Batch:
        """The transitions at the given slots, as a :class:`Batch` (tests, lessons)."""
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.size):
            raise ValueError(f"indices must lie in [0, {self.size}); got {idx.min()}..{idx.max()}")
        return Batch(**{k: torch.as_tensor(getattr(self, k)[idx], device=device) for k in self._ARRAYS})

    # ------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed to resume exactly, as numpy arrays (``np.savez``-able, no pickle).

        Only the filled part of the circular arrays is included; the queued steps
        of a running episode and the sampling generator's state are included too.
        """
        k = len(self._pending)
        return {
            **{name: getattr(self, name)[: self.size].copy() for name in self._ARRAYS},
            "meta": np.array([self.capacity, self.obs_dim, self.n, self.size, self._next], dtype=np.int64),
            "gamma": np.array(self.gamma, dtype=np.float64),
            "pending_obs": np.array([p[0] for p in self._pending], dtype=np.float32).reshape(k, self.obs_dim),
            "pending_actions": np.array([p[1] for p in self._pending], dtype=np.int64),
            "pending_rewards": np.array([p[2] for p in self._pending], dtype=np.float64),
            "pending_costs": np.array([p[3] for p in self._pending], dtype=np.float64),
            "pending_etas": np.array([p[4] for p in self._pending], dtype=np.float64),
            "rng_state": np.array(json.dumps(self._rng.bit_generator.state)),
        }

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore a :meth:`state_dict`; the buffer's shape parameters must match."""
        capacity, obs_dim, n, size, nxt = (int(v) for v in np.asarray(state["meta"]))
        mine = (self.capacity, self.obs_dim, self.n, self.gamma)
        theirs = (capacity, obs_dim, n, float(state["gamma"]))
        if mine != theirs:
            raise ValueError(
                f"replay state has (capacity, obs_dim, n, gamma)={theirs}; this buffer has {mine}"
            )
        for name in self._ARRAYS:
            arr = getattr(self, name)
            arr[:] = 0
            arr[:size] = state[name]
        self.size, self._next = size, nxt
        self._pending = deque(
            (np.array(o, dtype=np.float32), int(a), float(r), float(c), float(e))
            for o, a, r, c, e in zip(state["pending_obs"], state["pending_actions"], state["pending_rewards"],
                                     state["pending_costs"], state["pending_etas"])
        )
        self._rng.bit_generator.state = json.loads(str(state["rng_state"]))
