"""mergelab: human-aligned safe RL for highway on-ramp merging.

This package is the method; the evidence made with it (sweeps, the campaign,
statistics, tables, claims, studies, reports) lives beside it in ``mergestudy``,
which imports ``mergelab`` and never the other way round. The method is built in
layers, lowest first; each imports only the layers below it:

============ ============================================= ====================
folder       what                                          uses
============ ============================================= ====================
``core``     bicycle model, fuzzy cost limits, CMDP,       numpy, scipy
             reward and cost terms, action names, checks
``sim``      the scenario on highway-env, the MPC,         highway-env, osqp
             the action shields, observation wrappers
``agents``   decision makers: SACD, Dueling DQN, PPO's     torch (the learners)
             actor, the Lattice planner, scripted drivers
``training`` the method registry, training and resuming    everything below
             one run, evaluation, checkpoints, logs, seeds
``bench``    the method's speed (``mergelab bench``)       everything below
``ui``       the ``mergelab`` command, plots, widgets      everything below
============ ============================================= ====================

Short imports name the modules a lesson or a user reaches for first::

    from mergelab import fuzzy, mpc, shield, env, actions

Each short name is the module of the same name in its layer folder (``fuzzy``
is :mod:`mergelab.core.fuzzy`); the table ``SHORT_NAMES`` lists them. They are
imported on first use, so ``import mergelab`` stays light.

Importing the package registers the environment ``mergelab/OnRampMerge-v0``
with gymnasium.
"""

from importlib import import_module as _import_module

__version__ = "0.1.0"

SHORT_NAMES = {
    "actions": "mergelab.core.actions",
    "cmdp": "mergelab.core.cmdp",
    "costs": "mergelab.core.costs",
    "dynamics": "mergelab.core.dynamics",
    "fuzzy": "mergelab.core.fuzzy",
    "env": "mergelab.sim.env",
    "mpc": "mergelab.sim.mpc",
    "shield": "mergelab.sim.shield",
    "policies": "mergelab.agents.policies",
    "train": "mergelab.training.trainer",
    "evaluate": "mergelab.training.evaluation",
    "plots": "mergelab.ui.plots.road",
}
"""``from mergelab import NAME`` -> the module it stands for."""


def __getattr__(name: str):
    if name in SHORT_NAMES:
        module = _import_module(SHORT_NAMES[name])
        globals()[name] = module
        return module
    raise AttributeError(f"module 'mergelab' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *SHORT_NAMES])


from mergelab.sim.registration import register_envs as _register_envs  # noqa: E402

_register_envs()
