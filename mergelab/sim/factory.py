"""The one way to build the merge environment a method trains or is evaluated in.

:func:`make_env` stacks, around ``mergelab/OnRampMerge-v0``, the action shield
(when one is asked for) and the cost-limit observation of a risk-conditioned
policy (when one is asked for); densities are read by :func:`~mergelab.sim.density.parse_density`.
"""

from __future__ import annotations

import gymnasium as gym

from mergelab.sim.density import parse_density
from mergelab.sim.horizon_shield import wrap_shield
from mergelab.sim.registration import ENV_ID
from mergelab.sim.shield_names import SHIELDS


def make_env(density="medium", env_overrides: dict | None = None, shield: str | None = None,
             conditioning: dict | None = None, **make_kwargs) -> gym.Env:
    """The merge environment at ``density``, with ``env_overrides`` of its config.

    Parameters
    ----------
    density : preset name or rho (:func:`parse_density`).
    env_overrides : further keys of the environment's config (e.g. ``{"controller": "highway"}``).
    shield : None, or one of :data:`~mergelab.sim.shield_names.SHIELDS`.
    conditioning : None, or the keyword arguments of
        :class:`~mergelab.sim.eta_observation.EtaObservation` (a risk-conditioned policy's input).
    make_kwargs : passed to ``gymnasium.make`` (e.g. ``render_mode="rgb_array"``).

    Raises
    ------
    ValueError
        For an unknown density or shield.
    """
    import mergelab  # noqa: F401  (registers the environment)

    if shield is not None and shield not in SHIELDS:
        raise ValueError(f"shield={shield!r}; expected None or one of {list(SHIELDS)}")
    env = gym.make(ENV_ID, config={"density": parse_density(density), **(env_overrides or {})}, **make_kwargs)
    if shield is not None:
        env = wrap_shield(env, shield)
    if conditioning is not None:
        from mergelab.sim.eta_observation import EtaObservation

        env = EtaObservation(env, **conditioning)
    return env
