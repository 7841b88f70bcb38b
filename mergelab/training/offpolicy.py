"""The replay-buffer learners in the harness: the SACD variants and Dueling DQN (paper Algorithm 2).

One decision of Algorithm 2 (:meth:`OffPolicyTrainer.step`):

1. choose ``a_raw``: uniformly at random for the first ``learning_starts`` steps,
   then from the agent (SACD samples ``pi(.|s)``; Dueling DQN is epsilon-greedy);
2. step the (shielded) environment; the shield executes ``a_exec`` (= ``a_raw``
   when it does not intervene);
3. store ``(s, a_exec, r, c, s', terminated, truncated)`` with the episode's
   cost limit ``eta`` (Algorithm 2, line 9: the *executed* action; SACD's
   ``stored_action="proposed"`` stores ``a_raw`` instead);
4. every ``update_every`` steps, ``gradient_steps`` updates on minibatches from
   the buffer; a constrained agent compares its cost estimate with the ``eta``
   stored with the sampled transitions;
5. at an episode end, reset with the next episode's seed.

**Resuming is exact.** The environment cannot be pickled (its MPC holds an OSQP
solver), so the checkpoint stores the running episode's raw actions; resuming
resets that episode with its seed and replays them (the environment and the
shield are deterministic given both) and checks that the same observation is
reached. Networks, optimisers, the replay buffer and every RNG state are stored,
so a resumed run writes the same log and weights as an uninterrupted one
(``wall_time`` aside). Runs are deterministic on the CPU for a given seed and
thread count.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import torch

from mergelab.agents.sacd import NonFiniteLossError
from mergelab.training.config import TrainConfig
from mergelab.training.harness import Harness, TrainingDiverged, episode_seed


class OffPolicyTrainer(Harness):
    """The replay-buffer learners (:class:`~mergelab.agents.learner.OffPolicyLearner`: the SACD variants,
    plain or risk-conditioned, and Dueling DQN), one decision at a time."""

    STATE_KEYS = Harness.STATE_KEYS + ("agent", "buffer", "episode", "obs", "rng")
    COLLECT = "sync"
    """The ``TrainConfig.collect`` this class runs (the asynchronous one is its subclass)."""

    def __init__(self, config: TrainConfig, out=None, _resuming: bool = False):
        super().__init__(config, out)
        if not issubclass(self.method.trainer_cls, OffPolicyTrainer):
            raise ValueError(f"algo={config.algo!r} is trained by {self.method.trainer}, not by this loop")
        if config.collect != self.COLLECT:
            raise ValueError(f"collect={config.collect!r} is run by another trainer than {type(self).__name__}; "
                             "build it with mergelab.training.trainer.make_trainer (or resume_trainer)")
        self.env = self.make_env()
        torch.manual_seed(config.seed)
        np.random.seed(config.seed)
        random.seed(config.seed)
        learner = self.method.learner_cls(config.risk_conditioned)  # the registry names it
        self.learner = learner.from_spaces(self.env.observation_space, self.env.action_space, config.agent_config(),
                                           seed=config.seed)
        self.buffer = self.learner.make_buffer(seed=config.seed + 1)
        self.rng = np.random.default_rng([config.seed, 7])  # warm-up actions
        self._start_episode()

    @property
    def agent(self):
        """The learner (:class:`~mergelab.agents.sacd.SACD`, its risk-conditioned variant, or Dueling DQN)."""
        return self.learner

    def _start_episode(self) -> None:
        self.obs, info = self.env.reset(seed=episode_seed(self.config.seed, self.episodes))
        rho = float(info["rho"])
        self._new_episode(rho, self.episode_eta(rho, info))

    # ---------------------------------------------------------------- step
    def step(self) -> None:
        """One decision of Algorithm 2 and its updates. Raises NonFiniteLossError on a bad loss."""
        cfg = self.learner.config
        obs = self.obs
        if self.env_steps < cfg.learning_starts:
            raw = int(self.rng.integers(self.learner.n_actions))
        else:
            raw = int(self.learner.act(obs))
        next_obs, reward, terminated, truncated, info = self.env.step(raw)
        self._learn_from(obs, raw, reward, next_obs, terminated, truncated, info)
        if terminated or truncated:
            self._start_episode()
        else:
            self.obs = next_obs

    def _learn_from(self, obs, raw: int, reward: float, next_obs, terminated: bool, truncated: bool,
                    info: dict) -> None:
        """Steps 3-4 of one decision: store its transition, run the updates that are due, and close the
        episode it ended (``info`` needs ``cost``, ``shield``, and at an episode end ``success`` and ``crashed``)."""
        cfg = self.agent.config
        shield = info.get("shield")
        executed = int(shield["executed"]) if shield else raw
        self._record_step(raw, reward, info)
        stored = raw if cfg.stored_action == "proposed" else executed
        self.buffer.add(obs, stored, float(reward), float(info["cost"]), next_obs, terminated, truncated,
                        eta=self.ep["eta"])
        self.env_steps += 1
        if (self.env_steps >= cfg.learning_starts and len(self.buffer) > 0
                and self.env_steps % cfg.update_every == 0):
            for _ in range(cfg.gradient_steps):
                self._add_update_stats(self.learner.update(self.buffer.sample(cfg.batch_size, self.learner.device)))
        if terminated or truncated:
            self.learner.end_episode(self.ep["cost"], self.ep["eta"])
            self._end_episode(info)

    def _learn(self, until: int) -> None:
        while True:
            try:
                self.step()
            except NonFiniteLossError as err:
                where = (f"; the last good checkpoint {self.out / 'checkpoint.pt'} is kept"
                         if self.out is not None and (self.out / "checkpoint.pt").exists() else "")
                raise TrainingDiverged(f"training stopped at env step {self.env_steps}: {err}{where}") from err
            if not self._after_step():
                return

    # ---------------------------------------------------------------- log
    def _epoch_eta(self) -> float:
        """The mean limit of the stored transitions: what the multiplier meets in expectation."""
        n = len(self.buffer)
        return float(self.buffer.etas[:n].mean()) if n else self.ep["eta"]

    # ---------------------------------------------------------------- state
    def _agent_state(self) -> dict:
        buf = {k: (str(v) if v.dtype.kind in "US" else torch.from_numpy(np.array(v, copy=True)))
               for k, v in self.buffer.state_dict().items()}
        np_state, py_state = np.random.get_state(), random.getstate()
        return {
            "agent": self.learner.state_dict(), "policy": self.learner.policy_state(), "buffer": buf,
            "episode": json.dumps(self.ep),
            "obs": torch.from_numpy(np.asarray(self.obs, dtype=np.float32).copy()),
            "rng": {"trainer": json.dumps(self.rng.bit_generator.state),
                    "numpy": json.dumps([np_state[0], np_state[1].tolist(), *np_state[2:]]),
                    "python": json.dumps([py_state[0], list(py_state[1]), py_state[2]]),
                    "torch": torch.get_rng_state()},
        }

    def _load_agent_state(self, state: dict, path: Path) -> None:
        try:
            self.learner.load_state_dict(state["agent"])
            self.buffer.load_state_dict({k: (np.array(v) if isinstance(v, str) else v.numpy())
                                         for k, v in state["buffer"].items()})
            ep = json.loads(state["episode"])
            stored_obs = state["obs"].numpy()
            r = state["rng"]
            rng_states = (json.loads(r["trainer"]), json.loads(r["numpy"]), json.loads(r["python"]), r["torch"])
        except (KeyError, TypeError, ValueError, AttributeError, RuntimeError) as err:
            raise ValueError(f"{path}: the agent, buffer or RNG state is malformed ({type(err).__name__}: "
                             f"{err})") from None
        self._replay_episode(ep, stored_obs)
        # RNG states last: the replay must not disturb them
        self.rng.bit_generator.state = rng_states[0]
        name, keys, *rest = rng_states[1]
        np.random.set_state((name, np.array(keys, dtype=np.uint32), *rest))
        version, internal, gauss = rng_states[2]
        random.setstate((version, tuple(internal), gauss))
        torch.set_rng_state(rng_states[3])

    def _replay_episode(self, ep: dict, stored_obs: np.ndarray) -> None:
        """Re-create the running episode: its seed, then the raw actions taken so far."""
        self._start_episode()
        for a in ep["raw"]:
            self.obs, _, terminated, truncated, _ = self.env.step(a)
            if terminated or truncated:
                raise RuntimeError(f"replaying episode {self.episodes} ended early: is the environment "
                                   "deterministic?")
        if not np.array_equal(np.asarray(self.obs, dtype=np.float32), stored_obs):
            raise RuntimeError(f"replaying episode {self.episodes} reached another state than the checkpoint's: "
                               "the environment is not deterministic given its seed and actions")
        self.ep = ep


__all__ = ["OffPolicyTrainer"]
