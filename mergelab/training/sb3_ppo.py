"""PPO in the harness: Stable-Baselines3's PPO trained on reward − cost (the paper's on-policy baseline).

The paper's PPO baseline is constraint-free: it maximises ``r - c``. We use
Stable-Baselines3's PPO (the implementation users already trust; an optional
dependency, ``pip install 'mergelab[baselines]'``) inside the same
:class:`~mergelab.training.harness.Harness` as every other method, so its numbers sit
beside the others':

* **environment**: the harness's environment (no shield by default;
  ``--config shield=mpc`` puts the action shield in the loop, which the authors'
  PPO ignored), then :class:`RewardMinusCost` and :class:`SeededEpisodes`
  (episode ``k`` uses :func:`~mergelab.training.harness.episode_seed` ``(seed, k)``,
  the scenes every other method trains on);
* **learner and loop**: :class:`SB3PPO` is the adapter that gives SB3's PPO the learner interface
  of every method (:class:`~mergelab.agents.learner.Learner`: act, update, stats, state, load), and
  :class:`PPOTrainer` runs SB3's own ``learn`` loop with the update through it: SB3 collects a
  rollout of ``n_steps``, then ``SB3PPO.update`` runs one PPO phase on it;
* **log**: an SB3 callback feeds every environment step to the harness. ``q_loss``
  holds SB3's ``train/value_loss``, ``policy_loss`` its ``train/policy_gradient_loss``
  and ``entropy`` minus its ``train/entropy_loss`` (means over the PPO phases that
  ended in the epoch); ``updates`` is SB3's ``_n_updates``; ``eta`` is the mean cost
  limit of the epoch's episodes (logged, not used);
* **checkpoints hold tensors, never pickles**: the policy's and the optimiser's
  ``state_dict`` and SB3's counters. Resuming builds a fresh PPO with the stored
  hyperparameters and loads them. SB3's own ``PPO.load`` is never called: it
  unpickles (``cloudpickle``) entries of its zip file, which would run whatever
  code a crafted file holds;
* ``policy.pt`` holds the actor in mergelab's policy-file format
  (:mod:`mergelab.agents.ppo`), so ``mergelab evaluate`` runs it without SB3.

**Resuming is not bit-exact.** SB3 keeps neither its rollout buffer nor its RNG
states in a form we store, so a resumed run restarts the interrupted rollout and
the interrupted episode (from that episode's seed) and then samples differently
from an uninterrupted run. The log up to the checkpoint and the step count are kept.

Training stops at exactly ``steps`` environment steps (the callback ends the last
rollout early; that partial rollout is not trained on).
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from mergelab.agents.ppo import PPOConfig, policy_state_from_sb3
from mergelab.agents.sacd import NonFiniteLossError
from mergelab.training.config import TrainConfig
from mergelab.training.harness import Harness, TrainingDiverged, episode_seed
from mergelab.training.logs import nanmean


def _require_sb3():
    try:
        import stable_baselines3
    except ImportError as err:  # optional dependency
        raise ValueError("algo='ppo' needs stable-baselines3 (pip install 'mergelab[baselines]'): "
                         f"{err}") from None
    return stable_baselines3


class RewardMinusCost(gym.Wrapper):
    """Reward ``r - c`` with ``c = info["cost"]``; ``info["reward"]`` keeps the environment's ``r``
    (``info["rho"]``, the episode's density, comes from the environment)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        info["reward"] = float(reward)
        return obs, float(reward) - float(info["cost"]), terminated, truncated, info


class SeededEpisodes(gym.Wrapper):
    """Reset episode ``k`` with ``episode_seed(seed, k)``, whatever seed the caller passes.

    SB3's vectorised env resets itself without a seed at an episode's end; this
    keeps PPO on the same sequence of scenes as every other method.
    """

    def __init__(self, env: gym.Env, seed: int, first_episode: int = 0):
        super().__init__(env)
        self.run_seed, self.next_episode = int(seed), int(first_episode)

    def reset(self, *, seed=None, options=None):
        s = episode_seed(self.run_seed, self.next_episode)
        self.next_episode += 1
        return self.env.reset(seed=s, options=options)


class SB3PPO:
    """Stable-Baselines3's PPO as a :class:`~mergelab.agents.learner.Learner` (the adapter the harness trains).

    ``update`` is one PPO phase (``n_epochs`` passes of minibatches) on the rollout SB3 has
    collected in its own buffer, and returns SB3's logged losses; ``state_dict`` holds tensors and
    counters only (the policy's and the optimiser's ``state_dict``), never SB3's pickled zip.

    Parameters
    ----------
    env : gymnasium.Env
        The environment SB3 collects its rollouts from.
    config : PPOConfig
    seed : int
    """

    STATS = {"value_loss": "train/value_loss", "policy_loss": "train/policy_gradient_loss",
             "entropy": "train/entropy_loss"}
    """The statistics of :meth:`update` and the SB3 log keys they come from (entropy: minus SB3's entropy loss)."""

    def __init__(self, env: gym.Env, config: PPOConfig, seed: int = 0):
        sb3 = _require_sb3()
        self.config = config
        with torch.random.fork_rng():  # SB3 seeds torch globally; the caller's torch RNG stays as it was
            self.model = sb3.PPO("MlpPolicy", env, seed=seed, verbose=0, **config.sb3_kwargs())
        base = env.unwrapped
        self.obs_dim, self.n_actions = int(np.prod(base.observation_space.shape)), int(base.action_space.n)

    @property
    def updates(self) -> int:
        """SB3's count of gradient steps (``_n_updates``)."""
        return int(self.model._n_updates)

    def act(self, obs: np.ndarray, greedy: bool = False) -> int:
        action, _ = self.model.predict(np.asarray(obs, dtype=np.float32), deterministic=greedy)
        return int(np.asarray(action).reshape(-1)[0])

    def update(self, rollout) -> dict[str, float]:
        """One PPO phase on ``rollout`` (SB3's own rollout buffer, just filled); SB3's losses of it.

        Raises
        ------
        NonFiniteLossError
            If a loss is NaN or infinite (SB3 has already stepped: ``applied=True``).
        """
        if rollout is not self.model.rollout_buffer:
            raise ValueError("SB3's PPO trains on the rollout buffer it collected (model.rollout_buffer)")
        self.model.train()
        logged = self.model.logger.name_to_value
        stats = {k: logged.get(key, math.nan) for k, key in self.STATS.items()}
        stats["entropy"] = -stats["entropy"]
        for name, value in stats.items():
            if not math.isfinite(value):
                raise NonFiniteLossError(name, value, self.updates, applied=True)
        return stats

    def end_episode(self, cost: float, eta: float) -> None:
        """A training episode ended (nothing to remember: the cost is in the reward)."""

    def stats(self, mean) -> dict[str, float]:
        """``q_loss`` is SB3's value loss, ``policy_loss`` its policy-gradient loss, ``entropy`` the policy's."""
        return {"q_loss": mean("value_loss"), "policy_loss": mean("policy_loss"), "entropy": mean("entropy"),
                "updates": self.updates}

    def state_dict(self) -> dict:
        policy = self.model.policy
        return {"policy": {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()},
                "optimizer": policy.optimizer.state_dict(),
                "num_timesteps": int(self.model.num_timesteps), "n_updates": self.updates}

    def load_state_dict(self, state: dict) -> None:
        self.model.policy.load_state_dict(state["policy"])
        self.model.policy.optimizer.load_state_dict(state["optimizer"])
        self.model.num_timesteps = int(state["num_timesteps"])
        self.model._n_updates = int(state["n_updates"])

    def policy_state(self) -> dict:
        """The actor's weights in mergelab's format (:func:`mergelab.agents.ppo.load_ppo_policy`)."""
        return policy_state_from_sb3(self.model.policy, self.obs_dim, self.n_actions, self.config.hidden_sizes)


def _callback(trainer: "PPOTrainer"):
    from stable_baselines3.common.callbacks import BaseCallback

    class HarnessCallback(BaseCallback):
        """Feeds every environment step of a rollout to the trainer."""

        def _on_step(self) -> bool:
            return trainer._on_env_step(self.locals)

    return HarnessCallback(verbose=0)


class PPOTrainer(Harness):
    """SB3 PPO in the harness (``algo="ppo"``; ``config.agent`` holds :class:`~mergelab.agents.ppo.PPOConfig`
    overrides): SB3 collects each rollout, the learner's :meth:`SB3PPO.update` trains on it."""

    STATE_KEYS = Harness.STATE_KEYS + ("ppo",)

    def __init__(self, config: TrainConfig, out=None, _resuming: bool = False, _first_episode: int = 0):
        super().__init__(config, out)
        if self.method.trainer_cls is not PPOTrainer:
            raise ValueError(f"algo={config.algo!r} is trained by {self.method.trainer}, not by this loop")
        self.env = SeededEpisodes(RewardMinusCost(self.make_env()), config.seed, _first_episode)
        self.learner = self.method.learner_cls()(self.env, config.agent_config(), config.seed)
        self._new_episode(math.nan, math.nan)

    @property
    def model(self):
        """SB3's PPO."""
        return self.learner.model

    # ------------------------------------------------------------ learning
    def _learn(self, until: int) -> None:
        """SB3's ``learn`` loop, with the update through the learner: collect a rollout, then one PPO phase."""
        model = self.model
        try:
            total, callback = model._setup_learn(until - self.env_steps, _callback(self), reset_num_timesteps=False,
                                                 tb_log_name="PPO")
            callback.on_training_start(locals(), globals())
            while model.num_timesteps < total:
                if not model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps):
                    break  # the harness stopped: the partial rollout is not trained on
                model._update_current_progress_remaining(model.num_timesteps, total)
                self._add_update_stats(self.learner.update(model.rollout_buffer))
            callback.on_training_end()
        except NonFiniteLossError as err:
            raise TrainingDiverged(f"training stopped at env step {self.env_steps}: PPO {err.name} is "
                                   f"{err.value}") from err
        except ValueError as err:  # torch's Categorical refuses NaN logits before a loss is logged
            if all(torch.isfinite(p).all() for p in model.policy.parameters()):
                raise
            raise TrainingDiverged(f"training stopped at env step {self.env_steps}: PPO's weights "
                                   f"became non-finite ({err})") from err

    def _on_env_step(self, local: dict) -> bool:
        info, done = local["infos"][0], bool(local["dones"][0])
        self._record_step(int(np.asarray(local["actions"]).reshape(-1)[0]), info["reward"], info)
        self.env_steps = int(self.model.num_timesteps)
        if done:
            rho = float(info["rho"])
            self.ep["rho"], self.ep["eta"] = rho, self.episode_eta(rho, info)
            self._end_episode(info)
            self.learner.end_episode(self.ep["cost"], self.ep["eta"])
            self._new_episode(math.nan, math.nan)
        return self._after_step()

    # ------------------------------------------------------------ log
    def _epoch_eta(self) -> float:
        """The mean cost limit of the epoch's episodes (logged, not used)."""
        return nanmean([e["eta"] for e in self.epoch["episodes"]])

    def _agent_description(self) -> dict:
        return {**super()._agent_description(),
                "implementation": f"stable-baselines3 {_require_sb3().__version__} PPO('MlpPolicy')",
                "reward": "r - c (RewardMinusCost)", "resume": "continues from the saved weights; not bit-exact"}

    # ------------------------------------------------------------ state
    def _agent_state(self) -> dict:
        return {"ppo": self.learner.state_dict()}

    def _load_agent_state(self, state: dict, path: Path) -> None:
        try:
            self.learner.load_state_dict(state["ppo"])
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise ValueError(f"{path}: the PPO state is malformed ({type(err).__name__}: {err})") from None
        if self.model.num_timesteps != self.env_steps:
            raise ValueError(f"{path}: the PPO model is at step {self.model.num_timesteps}, the counters at "
                             f"{self.env_steps}")
        self.env.next_episode = self.episodes  # the interrupted episode restarts from its seed


__all__ = ["PPOTrainer", "RewardMinusCost", "SB3PPO", "SeededEpisodes"]
