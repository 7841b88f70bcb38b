"""Register mergelab's environments with gymnasium (idempotent)."""

import gymnasium as gym

ENV_ID = "mergelab/OnRampMerge-v0"


def register_envs() -> None:
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="mergelab.sim.env:OnRampMergeEnv")
