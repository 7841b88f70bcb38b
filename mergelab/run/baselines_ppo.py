"""PPO on the shared harness: Stable-Baselines3's PPO trained on reward − cost (SPEC §6).

The paper's PPO baseline is constraint-free: it maximises ``r - c``. We use
Stable-Baselines3's PPO (the implementation users already trust, an optional
dependency: ``pip install mergelab[test]`` installs it) and fit it into the
harness of :mod:`mergelab.run.train`, so its numbers sit beside the others':

* **environment**: the same :func:`~mergelab.run.train.make_env` (no shield by
  default; ``--config shield=mpc`` puts the action shield in the loop, which the
  authors' PPO ignored), then :class:`RewardMinusCost` and :class:`SeededEpisodes`
  (episode ``k`` uses :func:`~mergelab.run.train.episode_seed` ``(seed, k)``, the
  scenes every other method trains on);
* **log**: an SB3 callback (:class:`HarnessCallback`) sums each episode's
  environment reward (not ``r - c``), cost, success, crash and shield
  interventions, and writes one row of :data:`~mergelab.run.train.LOG_COLUMNS` every
  ``epoch_steps`` steps. ``q_loss`` holds SB3's ``train/value_loss``,
  ``policy_loss`` its ``train/policy_gradient_loss`` and ``entropy`` minus its
  ``train/entropy_loss`` (means over the PPO phases that ended in the epoch);
  ``updates`` is SB3's ``_n_updates`` (one per pass over a rollout); the SACD-only
  columns (``lambda``, ``alpha``, ``cost_loss``, ``alpha_loss``, ``qc``) are ``nan``;
  ``eta`` is the mean cost limit of the epoch's episodes (logged, not used);
* **checkpoints**: ``checkpoint.pt`` (kind ``mergelab.run.checkpoint/1``, method
  ``"ppo"``) holds SB3's ``model.save`` zip as bytes, the counters, the log and
  the episode accumulators, written atomically in one file; ``sb3_model.zip`` beside
  it is the same zip for ``PPO.load``; ``policy.pt`` holds the actor's weights in
  mergelab's policy-file format (:mod:`mergelab.agents.ppo`), so ``mergelab evaluate``
  runs it without SB3.

**Resuming is not bit-exact.** ``PPO.load`` restores the networks, the optimiser
and the step counter, but SB3 saves neither its rollout buffer nor its RNG
states, so a resumed run restarts the interrupted rollout and the interrupted
episode (from that episode's seed) and then samples differently from an
uninterrupted run. The log up to the checkpoint and the step count are kept.

Training stops at exactly ``steps`` environment steps (the callback ends the
last rollout early; that partial rollout is not trained on).
"""

from __future__ import annotations

import io
import json
import math
import os
import sys
import time
from collections import deque
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from mergelab.run import checkpoint as ckpt
from mergelab.agents.ppo import policy_state_from_sb3
from mergelab.run.train import (RECENT, LOG_COLUMNS, TrainConfig, TrainingDiverged, TrainResult, _nanmean,
                            append_log_row, config_segments, deterministic_torch, episode_seed, make_env,
                            provenance, stored_config, write_log_csv)

SB3_ZIP = "sb3_model.zip"


def _require_sb3():
    try:
        import stable_baselines3
    except ImportError as err:  # optional dependency
        raise ValueError("algo='ppo' needs stable-baselines3 (pip install 'mergelab[test]' or "
                         f"pip install stable-baselines3): {err}") from None
    return stable_baselines3


class RewardMinusCost(gym.Wrapper):
    """Reward ``r - c`` with ``c = info["cost"]``; ``info["reward"]`` keeps the environment's ``r``
    and ``info["rho"]`` the episode's density (a vectorised env has reset by the time the info is read)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        info["reward"] = float(reward)
        info["rho"] = float(self.env.unwrapped.rho)
        return obs, float(reward) - float(info["cost"]), terminated, truncated, info


class SeededEpisodes(gym.Wrapper):
    """Reset episode ``k`` with ``episode_seed(seed, k)``, whatever seed the caller passes.

    SB3's vectorised env resets itself without a seed at an episode's end; this
    keeps PPO on the same sequence of scenes as :class:`~mergelab.run.train.Trainer`.
    """

    def __init__(self, env: gym.Env, seed: int, first_episode: int = 0):
        super().__init__(env)
        self.run_seed, self.next_episode = int(seed), int(first_episode)

    def reset(self, *, seed=None, options=None):
        s = episode_seed(self.run_seed, self.next_episode)
        self.next_episode += 1
        return self.env.reset(seed=s, options=options)


def _callback_class():
    from stable_baselines3.common.callbacks import BaseCallback

    class HarnessCallback(BaseCallback):
        """Feeds every environment step and every finished PPO phase to a :class:`PPOTrainer`."""

        def __init__(self, trainer: "PPOTrainer"):
            super().__init__(verbose=0)
            self.trainer = trainer

        def _on_rollout_start(self) -> None:
            self.trainer._collect_losses(self.model)

        def _on_step(self) -> bool:
            return self.trainer._on_env_step(self.locals)

    return HarnessCallback


class PPOTrainer:
    """SB3 PPO in the harness; the interface of :class:`~mergelab.run.train.Trainer` (``run``, ``resume``).

    Parameters
    ----------
    config : TrainConfig
        ``algo="ppo"``; ``config.agent`` holds :class:`~mergelab.agents.ppo.PPOConfig` overrides.
    out : path-like, optional
        Run directory (``config.json``, ``log.csv``, ``checkpoint.pt``, ``policy.pt``, ``sb3_model.zip``).
    """

    def __init__(self, config: TrainConfig, out: str | os.PathLike | None = None, _model_zip: bytes | None = None,
                 _first_episode: int = 0):
        if config.method.backend != "sb3":
            raise ValueError(f"algo={config.algo!r}: PPOTrainer trains 'ppo' only")
        sb3 = _require_sb3()
        self.config, self.method = config, config.method
        self.preset = self.method
        self.shield = config.shield_predictor
        self.out = Path(out) if out is not None else None
        self.ppo_config = config.agent_config()
        self.env = SeededEpisodes(RewardMinusCost(make_env(config.density, config.env, self.shield)),
                                  config.seed, _first_episode)
        with deterministic_torch(config.threads):
            if _model_zip is None:
                self.model = sb3.PPO("MlpPolicy", self.env, seed=config.seed, verbose=0,
                                     **self.ppo_config.sb3_kwargs())
            else:
                self.model = sb3.PPO.load(io.BytesIO(_model_zip), env=self.env, device=self.ppo_config.device)
                self.model._last_obs = None  # reset the env: the interrupted episode restarts from its seed
        base = self.env.unwrapped
        self.obs_dim, self.n_actions = int(np.prod(base.observation_space.shape)), int(base.action_space.n)
        self.env_steps = int(self.model.num_timesteps)
        self.episodes = 0
        self.wall_time = 0.0
        self.log: list[dict] = []
        self.recent: deque[dict] = deque(maxlen=RECENT)
        self._seen_updates = int(self.model._n_updates)
        self._reset_epoch()
        self._new_episode()
        self._until = config.steps

    # ------------------------------------------------------------ accumulators
    def _new_episode(self) -> None:
        self.ep = {"return": 0.0, "cost": 0.0, "interventions": 0, "length": 0}

    def _reset_epoch(self) -> None:
        self.epoch = {"episodes": [], "updates": 0, "sums": dict.fromkeys(("value_loss", "policy_loss", "entropy"),
                                                                        0.0)}

    def _collect_losses(self, model) -> None:
        """After a PPO phase: add SB3's logged losses to the epoch (called at each rollout start)."""
        if int(model._n_updates) == self._seen_updates:
            return
        self._seen_updates = int(model._n_updates)
        v = model.logger.name_to_value
        vals = {"value_loss": v.get("train/value_loss", math.nan),
                "policy_loss": v.get("train/policy_gradient_loss", math.nan),
                "entropy": -v.get("train/entropy_loss", math.nan)}
        bad = [k for k, x in vals.items() if not math.isfinite(x)]
        if bad:
            raise TrainingDiverged(f"training stopped at env step {self.env_steps}: PPO {bad[0]} is "
                                   f"{vals[bad[0]]}")
        self.epoch["updates"] += 1
        for k, x in vals.items():
            self.epoch["sums"][k] += float(x)

    def _on_env_step(self, local: dict) -> bool:
        info, done = local["infos"][0], bool(local["dones"][0])
        ep = self.ep
        ep["return"] += float(info["reward"])
        ep["cost"] += float(info["cost"])
        ep["length"] += 1
        shield = info.get("shield")
        ep["interventions"] += int(bool(shield) and shield["situation"] is not None)
        self.env_steps = int(self.model.num_timesteps)
        self.wall_time = self._w0 + time.perf_counter() - self._t0
        if done:
            rho = float(info["rho"])
            summary = {"return": ep["return"], "cost": ep["cost"], "success": bool(info["success"]),
                       "crash": bool(info["crashed"]), "interventions": ep["interventions"],
                       "eta": self.config.eta_for(rho), "rho": rho, "length": ep["length"]}
            self.epoch["episodes"].append(summary)
            self.recent.append(summary)
            self.episodes += 1
            self._new_episode()
        if self.env_steps % self.config.epoch_steps == 0:
            row = self._log_row()
            if self.out is not None:
                append_log_row(self.out, row)
        if self.out is not None and self.env_steps % self.config.checkpoint_every == 0:
            self.save()
            self._saved_at = self.env_steps
        if self._bar is not None:
            self._bar.update(1)
        return self.env_steps < self._until

    def _log_row(self) -> dict:
        eps, n, s = self.epoch["episodes"], self.epoch["updates"], self.epoch["sums"]
        per = (lambda k: s[k] / n) if n else (lambda k: math.nan)  # noqa: E731
        nan = math.nan
        row = {"env_steps": self.env_steps, "episodes": self.episodes,
               "return": _nanmean([e["return"] for e in eps]), "cost": _nanmean([e["cost"] for e in eps]),
               "success": _nanmean([e["success"] for e in eps]), "crash": _nanmean([e["crash"] for e in eps]),
               "lambda": nan, "alpha": nan, "q_loss": per("value_loss"), "cost_loss": nan,
               "policy_loss": per("policy_loss"), "alpha_loss": nan, "entropy": per("entropy"),
               "interventions": _nanmean([e["interventions"] for e in eps]),
               "eta": _nanmean([e["eta"] for e in eps]), "wall_time": self.wall_time, "qc": nan,
               "updates": int(self.model._n_updates)}
        assert set(row) == set(LOG_COLUMNS)
        self.log.append(row)
        self._reset_epoch()
        return row

    # ---------------------------------------------------------------- loop
    def run(self, until: int | None = None, quiet: bool = True) -> TrainResult:
        """Train until ``until`` environment steps in total (default ``config.steps``)."""
        from tqdm.auto import tqdm

        until = self.config.steps if until is None else int(until)
        if until < self.env_steps:
            raise ValueError(f"steps={until} is below the {self.env_steps} steps already trained")
        self._until = until
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            write_log_csv(self.out, self.log)
            self._write_config_json()
        self._bar = tqdm(total=until, initial=self.env_steps, unit="step", dynamic_ncols=True,
                         disable=quiet or not sys.stderr.isatty(), desc="ppo")
        self._saved_at = None
        self._t0, self._w0 = time.perf_counter(), self.wall_time
        try:
            with deterministic_torch(self.config.threads):
                if self.env_steps < until:
                    try:
                        self.model.learn(total_timesteps=until - self.env_steps, callback=_callback_class()(self),
                                         reset_num_timesteps=False, progress_bar=False)
                    except ValueError as err:  # torch's Categorical refuses NaN logits before a loss is logged
                        if all(torch.isfinite(p).all() for p in self.model.policy.parameters()):
                            raise
                        raise TrainingDiverged(f"training stopped at env step {self.env_steps}: PPO's weights "
                                               f"became non-finite ({err})") from err
            if self.out is not None and self._saved_at != self.env_steps:
                self.save()
        finally:
            self._bar.close()
            self._bar = None
        return TrainResult(self.out, self.env_steps, self.episodes, list(self.log), self.wall_time)

    _bar = None

    # ------------------------------------------------------------ files
    def _write_config_json(self) -> None:
        path = self.out / "config.json"
        doc = {"method": self.method.name, "label": self.method.label, "shield": self.shield,
               "train": asdict(self.config), "agent": asdict(self.ppo_config), "eta_rule": self.config.eta_rule(),
               "obs_dim": self.obs_dim, "n_actions": self.n_actions,
               "implementation": f"stable-baselines3 {_require_sb3().__version__} PPO('MlpPolicy')",
               "reward": "r - c (RewardMinusCost)", "resume": "continues from the saved model; not bit-exact",
               "episode_seeds": "numpy SeedSequence([seed, episode]).generate_state(1, uint32)",
               "log_columns": list(LOG_COLUMNS), **provenance(self.config.threads),
               "segments": config_segments(path, self.env_steps, self.config)}
        ckpt.atomic_write_json(path, doc)

    def _model_zip(self) -> bytes:
        buf = io.BytesIO()
        self.model.save(buf)
        return buf.getvalue()

    def policy_state(self) -> dict:
        """The actor's weights in mergelab's format (:func:`mergelab.agents.ppo.load_ppo_policy`)."""
        return policy_state_from_sb3(self.model.policy, self.obs_dim, self.n_actions, self.ppo_config.hidden_sizes)

    def policy_file(self) -> dict:
        """The ``policy.pt`` content."""
        from datetime import datetime, timezone

        return {"kind": ckpt.POLICY_KIND, "method": self.method.name, "label": self.method.label,
                "shield": self.shield, "obs_dim": self.obs_dim, "n_actions": self.n_actions,
                "hidden_sizes": list(self.ppo_config.hidden_sizes), "policy": self.policy_state(),
                "eta_rule": self.config.eta_rule(), "density": str(self.config.density),
                "env": dict(self.config.env), "seed": self.config.seed, "env_steps": self.env_steps,
                "episodes": self.episodes, "wall_time": self.wall_time, "commit": ckpt.git_commit() or "",
                "date": datetime.now(timezone.utc).isoformat(timespec="seconds")}

    def state(self, model_zip: bytes) -> dict:
        """The ``checkpoint.pt`` content."""
        return {"kind": ckpt.CHECKPOINT_KIND, "method": self.method.name, "shield": self.shield,
                "train_config": json.dumps(asdict(self.config)),
                "sb3_zip": torch.frombuffer(bytearray(model_zip), dtype=torch.uint8).clone(),
                "policy": self.policy_state(),
                "counters": {"env_steps": self.env_steps, "episodes": self.episodes, "wall_time": self.wall_time},
                "epoch": json.dumps(self.epoch), "recent": json.dumps(list(self.recent)),
                "log": json.dumps(self.log)}

    def save(self) -> None:
        """Write ``checkpoint.pt``, ``sb3_model.zip`` and ``policy.pt`` atomically."""
        blob = self._model_zip()
        ckpt.save(self.state(blob), self.out / "checkpoint.pt")
        ckpt.atomic_write_bytes(self.out / SB3_ZIP, lambda f: f.write(blob))
        ckpt.save(self.policy_file(), self.out / "policy.pt")

    @classmethod
    def resume(cls, out: str | os.PathLike, **changes) -> "PPOTrainer":
        """Continue the PPO run in ``out`` (``changes``: ``steps``, ``checkpoint_every``); not bit-exact.

        Raises
        ------
        FileNotFoundError, ValueError
            If the checkpoint is missing, unreadable, of another kind or method, or a change is not allowed.
        """
        allowed = {"steps", "checkpoint_every"}
        bad = sorted(set(changes) - allowed)
        if bad:
            raise ValueError(f"cannot change {bad} when resuming; only {sorted(allowed)}")
        out = Path(out)
        state = ckpt.load(out / "checkpoint.pt", ckpt.CHECKPOINT_KIND, method="ppo")
        config = stored_config(state, **changes)
        c = state["counters"]
        self = cls(config, out, _model_zip=state["sb3_zip"].numpy().tobytes(), _first_episode=int(c["episodes"]))
        if self.env_steps != int(c["env_steps"]):
            raise ValueError(f"{out / 'checkpoint.pt'}: the SB3 model is at step {self.env_steps}, the counters "
                             f"at {c['env_steps']}")
        self.episodes, self.wall_time = int(c["episodes"]), float(c["wall_time"])
        self.epoch = json.loads(state["epoch"])
        self.recent = deque(json.loads(state["recent"]), maxlen=RECENT)
        self.log = json.loads(state["log"])
        return self


__all__ = ["PPOTrainer", "RewardMinusCost", "SB3_ZIP", "SeededEpisodes"]
