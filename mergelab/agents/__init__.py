"""Decision makers that learn (SPEC §6): they see only numpy observations, integer
actions and gymnasium spaces, never the simulator.

* :mod:`~mergelab.agents.replay`: n-step replay buffer with float costs;
* :mod:`~mergelab.agents.networks`: MLP, Q network, categorical policy;
* :mod:`~mergelab.agents.sacd`: (Lagrangian) SAC-Discrete;
* :mod:`~mergelab.agents.presets`: the paper's methods as named presets.
"""

from mergelab.agents.networks import CategoricalPolicy, QNetwork, mlp
from mergelab.agents.presets import PRESETS, Preset, get_preset, preset_names
from mergelab.agents.replay import Batch, NStepReplayBuffer
from mergelab.agents.sacd import SACD, NonFiniteLossError, SACDConfig, load_policy

__all__ = [
    "Batch",
    "CategoricalPolicy",
    "NStepReplayBuffer",
    "NonFiniteLossError",
    "PRESETS",
    "Preset",
    "QNetwork",
    "SACD",
    "SACDConfig",
    "get_preset",
    "load_policy",
    "mlp",
    "preset_names",
]
