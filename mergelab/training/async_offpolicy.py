"""Two-core collection (``collect="async"``): an actor process collects while the learner updates.

In the paper's loop (:class:`~mergelab.training.offpolicy.OffPolicyTrainer`) one process acts, steps
the shielded environment, stores the transition and updates, one after the other, so on a two-core
machine one core waits. Here the acting half runs in an actor process
(:class:`~mergelab.training.actor.Actor`: the environment, the shield, a copy of the policy) and the
learner keeps the replay buffer, the networks and the optimisers, on a fixed schedule of blocks of
``block_steps`` environment steps:

* the actor collects block ``k`` (steps ``[kB, (k+1)B)``) with the policy the learner had when it
  began to learn from block ``k-1``;
* meanwhile the learner learns from block ``k-1``, one step at a time exactly as the synchronous loop
  does (store the transition with its episode's eta, the updates that are due, the episode's end), so
  the updates per environment step, the logs, the evaluations and the checkpoints are the synchronous
  ones; only the data each update sees was collected by a policy one block older.

The schedule never depends on which process is faster (the learner waits for a block, the actor for
its weights), so a run is reproducible: the same seed gives the same log and weights, and a resumed
run the same as an uninterrupted one. A checkpoint holds, beside the synchronous trainer's state, the
unlearnt rest of the current block, the actor's state at that block's end and the weights of the
block after it; the block in flight is collected again on resume.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from mergelab.training.actor import actor_main, initial_state
from mergelab.training.config import TrainConfig
from mergelab.training.offpolicy import OffPolicyTrainer
from mergelab.training.workers import Worker, start_server, to_numpy

BLOCK_LISTS = ("raw", "reward", "terminated", "truncated", "info", "reset")
"""Per-step entries of a block besides its observations (:meth:`~mergelab.training.actor.Actor.collect`)."""


class AsyncOffPolicyTrainer(OffPolicyTrainer):
    """The SACD presets with the two-core collection; see the module docstring."""

    COLLECT = "async"
    STATE_KEYS = OffPolicyTrainer.STATE_KEYS + ("collector",)

    def __init__(self, config: TrainConfig, out=None, _resuming: bool = False):
        start_server()  # the actor's process is ready sooner
        super().__init__(config, out, _resuming)
        self.block_steps = config.block_steps
        self._block = _empty_block(self.agent.obs_dim)  # the block being learnt from, from _pos on
        self._pos = 0
        self._blocks = 0  # blocks received from the actor
        self._actor_state = initial_state(self.rng, self.agent.seed)  # at the end of the last block received
        self._actor_weights = self.agent.policy_state()  # the policy of the next block the actor collects
        self._actor: Worker | None = None
        self._in_flight = False

    # ------------------------------------------------------------ the loop
    def _learn(self, until: int) -> None:
        self._actor = Worker(actor_main, self.config, to_numpy(self._actor_state), name="actor")
        self._in_flight = False
        try:
            self._request()
            super()._learn(until)
        finally:
            self._actor.close()
            self._actor = None

    def _request(self) -> None:
        """Ask for the next block, unless it lies wholly beyond this run's end."""
        if not self._in_flight and self._blocks * self.block_steps < self._until:
            self._actor.send(("collect", self.block_steps, to_numpy(self._actor_weights)))
            self._in_flight = True

    def _receive(self) -> None:
        """Take the block in flight, and send the actor the weights of the block after it: the learner's
        own now, before it learns from this one."""
        _, block, state = self._actor.recv()
        self._in_flight = False
        self._block, self._pos = block, 0
        self._actor_state = state
        self._blocks += 1
        self._actor_weights = self.agent.policy_state()
        self._request()

    def step(self) -> None:
        """Learn from the next collected step (waiting for its block if needed)."""
        if self._pos == len(self._block["raw"]):
            self._receive()
        b, i = self._block, self._pos
        self._pos += 1
        self._learn_from(b["obs"][i], b["raw"][i], b["reward"][i], b["next_obs"][i], b["terminated"][i],
                         b["truncated"][i], b["info"][i])
        reset = b["reset"][i]
        if reset is not None:  # the actor began the next episode after this step
            self._new_episode(reset["rho"], reset["eta"])
            self.obs = reset["obs"]
        else:
            self.obs = b["next_obs"][i]

    # ------------------------------------------------------------ state
    def _agent_state(self) -> dict:
        rest = {k: self._block[k][self._pos:] for k in ("obs", "next_obs", *BLOCK_LISTS)}
        resets = [None if r is None else {**r, "obs": np.asarray(r["obs"]).tolist()} for r in rest["reset"]]
        actor = {k: v for k, v in self._actor_state.items() if k not in ("obs", "sampler")}
        obs = self._actor_state["obs"]  # None before the first block
        return {**super()._agent_state(), "collector": {
            "blocks": self._blocks,
            "rest": json.dumps({**{k: list(rest[k]) for k in BLOCK_LISTS if k != "reset"}, "reset": resets}),
            "rest_obs": torch.from_numpy(np.array(rest["obs"])),
            "rest_next_obs": torch.from_numpy(np.array(rest["next_obs"])),
            "actor": json.dumps(actor),
            "actor_obs": torch.zeros(0) if obs is None else torch.from_numpy(np.array(obs, dtype=np.float32)),
            "actor_sampler": torch.as_tensor(np.asarray(self._actor_state["sampler"])),
            "weights": self._actor_weights}}

    def _load_agent_state(self, state: dict, path: Path) -> None:
        super()._load_agent_state(state, path)
        try:
            c = state["collector"]
            rest = json.loads(c["rest"])
            rest["reset"] = [None if r is None else {**r, "obs": np.asarray(r["obs"], dtype=np.float32)}
                             for r in rest["reset"]]
            block = {"obs": c["rest_obs"].numpy().copy(), "next_obs": c["rest_next_obs"].numpy().copy(), **rest}
            if any(len(block[k]) != len(block["raw"]) for k in ("obs", "next_obs", *BLOCK_LISTS)):
                raise ValueError("the rest of the block has lists of different lengths")
            obs = c["actor_obs"].numpy().copy()
            actor = {**json.loads(c["actor"]), "obs": obs if obs.size else None,
                     "sampler": c["actor_sampler"].numpy().copy()}
            blocks, weights = int(c["blocks"]), c["weights"]
            if not isinstance(weights, dict) or "state_dict" not in weights:
                raise ValueError("the actor's weights are not a policy state")
        except (KeyError, TypeError, ValueError, AttributeError, RuntimeError) as err:
            raise ValueError(f"{path}: the collector's state is malformed ({type(err).__name__}: {err})") from None
        self._block, self._pos, self._blocks = block, 0, blocks
        self._actor_state, self._actor_weights = actor, weights

    def _replay_episode(self, ep: dict, stored_obs: np.ndarray) -> None:
        """The learner has no running episode to replay: the actor replays its own."""
        self.ep, self.obs = ep, stored_obs


def _empty_block(obs_dim: int) -> dict:
    return {"obs": np.empty((0, obs_dim), np.float32), "next_obs": np.empty((0, obs_dim), np.float32),
            **{k: [] for k in BLOCK_LISTS}}


__all__ = ["AsyncOffPolicyTrainer"]
