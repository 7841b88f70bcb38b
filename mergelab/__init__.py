"""mergelab: human-aligned safe RL for highway on-ramp merging.

Importing the package registers the environment ``mergelab/OnRampMerge-v0``
with gymnasium.
"""

__version__ = "0.1.0"

from mergelab.registration import register_envs as _register_envs

_register_envs()
