"""Layer 3, the decision makers. The learners see only numpy observations, integer actions and
gymnasium spaces, never the simulator; the planners read the road through the environment's accessors.

* :mod:`~mergelab.agents.replay`: n-step replay buffer with float costs and per-transition cost limits;
* :mod:`~mergelab.agents.networks`: MLP, Q network, categorical policy;
* :mod:`~mergelab.agents.learner`: what the training harness asks of every learner;
* :mod:`~mergelab.agents.sacd`: (Lagrangian) SAC-Discrete, its hyperparameters in
  :mod:`~mergelab.agents.sacd_config`, its multiplier in :mod:`~mergelab.agents.lagrange`, what a
  losses function of its update must be in :mod:`~mergelab.agents.loss_functions`;
  :mod:`~mergelab.agents.risk`: its risk-conditioned variant;
* :mod:`~mergelab.agents.dqn`, :mod:`~mergelab.agents.ppo`: the baselines' networks;
* :mod:`~mergelab.agents.lattice`, :mod:`~mergelab.agents.policies`: planners and hand-written drivers.

The names below are imported on first use, so that ``import mergelab.agents`` stays light. The
methods of the paper (which learner, with which switches and shield) are named in one registry,
:mod:`mergelab.training.methods`.
"""

from importlib import import_module as _import_module

_WHERE = {
    "CategoricalPolicy": "networks", "QNetwork": "networks", "mlp": "networks",
    "Lagrange": "lagrange", "Learner": "learner",
    "Batch": "replay", "NStepReplayBuffer": "replay",
    "SACD": "sacd", "NonFiniteLossError": "sacd", "sacd_losses": "sacd", "SACDConfig": "sacd_config", "load_policy": "sacd",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(_import_module(f"mergelab.agents.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'mergelab.agents' has no attribute {name!r}")
