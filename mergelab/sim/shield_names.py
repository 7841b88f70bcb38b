"""The names of the action shields: what ``shield=`` and ``predictor=`` can say, everywhere.

==============  ==================================================================================
name            shield
==============  ==================================================================================
``"mpc"``       the paper's rules (Algorithm 3, :mod:`mergelab.sim.shield`), the MPC's prediction
``"simple"``    the paper's rules with the constant-velocity prediction (the SACD-λ-Simple ablation)
``"horizon"``   the horizon shield (:mod:`mergelab.sim.horizon_shield`): whole horizon, footprints
==============  ==================================================================================

The paper's rules are one shield with two predictors, so :data:`PREDICTORS` names both the
predictors and the paper's shields; :data:`SHIELDS` adds the horizon shield. The options of a
training run or an evaluation (the method's own shield, or none) are
:data:`mergelab.training.config.SHIELD_CHOICES`.

Nothing is imported here, so that a command's ``--help`` and a preset's check read these names
without starting the simulator.
"""

PREDICTORS = ("mpc", "simple")
"""The predictors of the paper's shield (and of the cost term ``c_r``): its two shields."""
SHIELDS = (*PREDICTORS, "horizon")
"""Every shield :func:`mergelab.sim.horizon_shield.wrap_shield` builds, by name."""

__all__ = ["PREDICTORS", "SHIELDS"]
