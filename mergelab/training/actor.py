"""The actor of the two-core collection: it drives the environment with a frozen copy of the policy.

In a run with ``collect="async"`` (docs/modelling.md#two-core-collection) the actor owns the acting half
of the paper's loop: the (shielded) environment, the episode seeds (:func:`episode_seed`, as the
synchronous loop draws them), the warm-up actions and the policy's action sampler. It collects one block
of environment steps at a time with the policy weights it is sent for that block, and returns the block's
transitions together with its own state at the block's end, from which a checkpoint restarts it. It
never sees the replay buffer, the critics or the optimisers: the learner
(:mod:`mergelab.training.async_offpolicy`) owns those.

The actor runs in its own process (:func:`actor_main`, a :class:`~mergelab.training.workers.Worker`),
but it is a plain object that a test can drive in-process too.
"""

from __future__ import annotations

import numpy as np
import torch

from mergelab.sim.factory import make_env
from mergelab.training.config import TrainConfig
from mergelab.training.evaluation import rebuild_policy
from mergelab.training.harness import episode_seed
from mergelab.training.workers import STOP, to_numpy, to_torch


def initial_state(warmup_rng: np.random.Generator, sampler_seed: int) -> dict:
    """The actor's state before the first step of a run: episode 0 not yet reset, the warm-up actions'
    generator (the synchronous trainer's own, so that the warm-up is the same) and the sampler's seed
    (the agent's, as in the synchronous loop)."""
    return {"env_steps": 0, "episodes": 0, "raw": [], "obs": None, "rng": warmup_rng.bit_generator.state,
            "sampler": torch.Generator().manual_seed(int(sampler_seed)).get_state()}


class Actor:
    """Acts in the training environment, one block at a time; see the module docstring.

    Parameters
    ----------
    config : TrainConfig
        The run's configuration (environment, shield, density, cost-limit rule, seed, warm-up length).
    state : dict
        Where to start: :func:`initial_state` for a fresh run, or :meth:`state` of an earlier actor (the
        running episode is reset with its seed and replayed up to the stored step).
    """

    def __init__(self, config: TrainConfig, state: dict):
        self.config = config
        self.env = make_env(config.density, config.env, config.shield_name, config.conditioning())
        self.rule = config.cost_limit_rule()
        self.learning_starts = int(config.agent_config().learning_starts)
        self.n_actions = int(self.env.action_space.n)
        self.rng = np.random.default_rng()
        self.sampler = torch.Generator()
        self.policy = None
        self.load(state)

    # ------------------------------------------------------------ episodes
    def _reset(self) -> dict:
        """Reset the next episode with its seed; returns its density, cost limit and first observation."""
        self.obs, info = self.env.reset(seed=episode_seed(self.config.seed, self.episodes))
        self.raw: list[int] = []
        rho = float(info["rho"])
        eta = float(info["eta"]) if self.rule is None else self.rule.eta(rho)  # as Harness.episode_eta
        return {"rho": rho, "eta": eta, "obs": np.asarray(self.obs, dtype=np.float32).copy()}

    def _action(self, obs) -> int:
        if self.env_steps < self.learning_starts:
            return int(self.rng.integers(self.n_actions))
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(1, -1)
        return int(self.policy.sample(x, self.sampler)[0])

    # ------------------------------------------------------------ one block
    def collect(self, steps: int, policy_state: dict | None) -> dict:
        """``steps`` decisions with the policy of ``policy_state`` (None: keep the current one).

        Returns
        -------
        dict
            ``obs``, ``next_obs`` (arrays, one row per step), and per step ``raw`` (the policy's action),
            ``reward``, ``terminated``, ``truncated``, ``info`` (``cost``, ``shield`` with ``executed``
            and ``situation``, ``success``, ``crashed``) and ``reset`` (None, or the density, cost limit and
            first observation of the episode that began after this step).
        """
        if policy_state is not None:
            self.policy = rebuild_policy(policy_state)
        dim = int(np.prod(self.env.observation_space.shape))
        block = {"obs": np.empty((steps, dim), np.float32), "next_obs": np.empty((steps, dim), np.float32),
                 "raw": [], "reward": [], "terminated": [], "truncated": [], "info": [], "reset": []}
        for i in range(steps):
            raw = self._action(self.obs)
            next_obs, reward, terminated, truncated, info = self.env.step(raw)
            shield = info.get("shield")
            block["obs"][i], block["next_obs"][i] = self.obs, next_obs
            block["raw"].append(raw)
            block["reward"].append(float(reward))
            block["terminated"].append(bool(terminated))
            block["truncated"].append(bool(truncated))
            block["info"].append({"cost": float(info["cost"]), "success": bool(info["success"]),
                                  "crashed": bool(info["crashed"]),
                                  "shield": {"executed": int(shield["executed"]), "situation": shield["situation"]}
                                  if shield else None})
            self.env_steps += 1
            if terminated or truncated:
                self.episodes += 1
                block["reset"].append(self._reset())
            else:
                self.raw.append(raw)
                self.obs = next_obs
                block["reset"].append(None)
        return block

    # ------------------------------------------------------------ state
    def state(self) -> dict:
        """Where the actor stands: counters, the running episode's raw actions and observation, RNG states."""
        return {"env_steps": self.env_steps, "episodes": self.episodes, "raw": list(self.raw),
                "obs": np.asarray(self.obs, dtype=np.float32).copy(), "rng": self.rng.bit_generator.state,
                "sampler": self.sampler.get_state()}

    def load(self, state: dict) -> None:
        """Continue from :meth:`state` (or :func:`initial_state`): reset the running episode with its seed,
        replay its raw actions, and check that the stored observation is reached."""
        self.env_steps, self.episodes = int(state["env_steps"]), int(state["episodes"])
        self._reset()
        for a in state["raw"]:
            self.obs, _, terminated, truncated, _ = self.env.step(int(a))
            if terminated or truncated:
                raise RuntimeError(f"replaying episode {self.episodes} ended early: is the environment "
                                   "deterministic?")
        self.raw = [int(a) for a in state["raw"]]
        stored = state["obs"]
        if stored is not None and not np.array_equal(np.asarray(self.obs, dtype=np.float32), np.asarray(stored)):
            raise RuntimeError(f"replaying episode {self.episodes} reached another state than the stored one: "
                               "the environment is not deterministic given its seed and actions")
        self.rng.bit_generator.state = state["rng"]
        self.sampler.set_state(state["sampler"])


def actor_main(conn, config: TrainConfig, state: dict) -> None:
    """The actor process: build the :class:`Actor`, then answer ``("collect", steps, policy_state)`` with
    ``("block", block, state)`` until told to stop (tensors travel as numpy arrays)."""
    actor = Actor(config, to_torch(state))
    while True:
        message = conn.recv()
        if message == STOP:
            return
        _, steps, policy_state = message
        block = actor.collect(int(steps), None if policy_state is None else to_torch(policy_state))
        conn.send(("block", block, to_numpy(actor.state())))
