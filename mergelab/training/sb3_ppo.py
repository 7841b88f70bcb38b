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
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from mergelab.agents.ppo import policy_state_from_sb3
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


def _callback(trainer: "PPOTrainer"):
    from stable_baselines3.common.callbacks import BaseCallback

    class HarnessCallback(BaseCallback):
        """Feeds every environment step and every finished PPO phase to the trainer."""

        def _on_rollout_start(self) -> None:
            trainer._collect_losses()

        def _on_step(self) -> bool:
            return trainer._on_env_step(self.locals)

    return HarnessCallback(verbose=0)


class PPOTrainer(Harness):
    """SB3 PPO in the harness (``algo="ppo"``; ``config.agent`` holds :class:`~mergelab.agents.ppo.PPOConfig`
    overrides)."""

    STATE_KEYS = Harness.STATE_KEYS + ("ppo",)

    def __init__(self, config: TrainConfig, out=None, _resuming: bool = False, _first_episode: int = 0):
        super().__init__(config, out)
        if self.method.trainer != "ppo":
            raise ValueError(f"algo={config.algo!r}: PPOTrainer trains 'ppo' only")
        sb3 = _require_sb3()
        self.ppo_config = config.agent_config()
        self.env = SeededEpisodes(RewardMinusCost(self.make_env()), config.seed, _first_episode)
        with torch.random.fork_rng():  # SB3 seeds torch globally; the caller's torch RNG stays as it was
            self.model = sb3.PPO("MlpPolicy", self.env, seed=config.seed, verbose=0,
                                 **self.ppo_config.sb3_kwargs())
        base = self.env.unwrapped
        self.obs_dim, self.n_actions = int(np.prod(base.observation_space.shape)), int(base.action_space.n)
        self._seen_updates = 0
        self._new_episode(math.nan, math.nan)

    # ------------------------------------------------------------ learning
    def _learn(self, until: int) -> None:
        try:
            self.model.learn(total_timesteps=until - self.env_steps, callback=_callback(self),
                             reset_num_timesteps=False, progress_bar=False)
        except ValueError as err:  # torch's Categorical refuses NaN logits before a loss is logged
            if all(torch.isfinite(p).all() for p in self.model.policy.parameters()):
                raise
            raise TrainingDiverged(f"training stopped at env step {self.env_steps}: PPO's weights "
                                   f"became non-finite ({err})") from err

    def _collect_losses(self) -> None:
        """After a PPO phase: add SB3's logged losses to the epoch (called at each rollout start)."""
        if int(self.model._n_updates) == self._seen_updates:
            return
        self._seen_updates = int(self.model._n_updates)
        v = self.model.logger.name_to_value
        vals = {"value_loss": v.get("train/value_loss", math.nan),
                "policy_loss": v.get("train/policy_gradient_loss", math.nan),
                "entropy": -v.get("train/entropy_loss", math.nan)}
        bad = [k for k, x in vals.items() if not math.isfinite(x)]
        if bad:
            raise TrainingDiverged(f"training stopped at env step {self.env_steps}: PPO {bad[0]} is "
                                   f"{vals[bad[0]]}")
        self._add_update_stats(vals)

    def _on_env_step(self, local: dict) -> bool:
        info, done = local["infos"][0], bool(local["dones"][0])
        self._record_step(int(np.asarray(local["actions"]).reshape(-1)[0]), info["reward"], info)
        self.env_steps = int(self.model.num_timesteps)
        if done:
            rho = float(info["rho"])
            self.ep["rho"], self.ep["eta"] = rho, self.episode_eta(rho, info)
            self._end_episode(info)
            self._new_episode(math.nan, math.nan)
        return self._after_step()

    def _greedy_action(self, obs: np.ndarray) -> int:
        action, _ = self.model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        return int(np.asarray(action).reshape(-1)[0])

    # ------------------------------------------------------------ log
    def _agent_row(self) -> dict:
        per, nan = self._epoch_mean, math.nan
        eps = self.epoch["episodes"]
        return {"lambda": nan, "alpha": nan, "q_loss": per("value_loss"), "cost_loss": nan,
                "policy_loss": per("policy_loss"), "alpha_loss": nan, "entropy": per("entropy"),
                "eta": nanmean([e["eta"] for e in eps]), "qc": nan, "updates": int(self.model._n_updates)}

    def _agent_description(self) -> dict:
        return {"agent": asdict(self.ppo_config), "obs_dim": self.obs_dim, "n_actions": self.n_actions,
                "implementation": f"stable-baselines3 {_require_sb3().__version__} PPO('MlpPolicy')",
                "reward": "r - c (RewardMinusCost)", "resume": "continues from the saved weights; not bit-exact"}

    # ------------------------------------------------------------ state
    def _policy_state(self) -> dict:
        """The actor's weights in mergelab's format (:func:`mergelab.agents.ppo.load_ppo_policy`)."""
        return policy_state_from_sb3(self.model.policy, self.obs_dim, self.n_actions, self.ppo_config.hidden_sizes)

    def _agent_state(self) -> dict:
        policy = self.model.policy
        return {"ppo": {"policy": {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()},
                        "optimizer": policy.optimizer.state_dict(),
                        "num_timesteps": int(self.model.num_timesteps), "n_updates": int(self.model._n_updates)}}

    def _load_agent_state(self, state: dict, path: Path) -> None:
        ppo = state["ppo"]
        try:
            self.model.policy.load_state_dict(ppo["policy"])
            self.model.policy.optimizer.load_state_dict(ppo["optimizer"])
            self.model.num_timesteps = int(ppo["num_timesteps"])
            self.model._n_updates = self._seen_updates = int(ppo["n_updates"])
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise ValueError(f"{path}: the PPO state is malformed ({type(err).__name__}: {err})") from None
        if self.model.num_timesteps != self.env_steps:
            raise ValueError(f"{path}: the PPO model is at step {self.model.num_timesteps}, the counters at "
                             f"{self.env_steps}")
        self.env.next_episode = self.episodes  # the interrupted episode restarts from its seed


__all__ = ["PPOTrainer", "RewardMinusCost", "SeededEpisodes"]
