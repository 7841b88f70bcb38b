"""Feeding the cost limit to the policy: an observation wrapper for risk-conditioned agents.

:class:`EtaObservation` appends ``eta / eta_scale`` to every observation. eta is
fixed per episode, from a fixed ``eta``, or from the fuzzy module's
``cost_limit(rho, risk)`` of the episode's own density, with ``risk`` fixed or
drawn per episode from ``risk_range`` (training a policy for every user).
``info["eta"]`` and ``info["risk"]`` report what the episode used.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mergelab.core.eta import CostLimitRule, check_risk


class EtaObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Append the episode's cost limit to the observation (last feature, ``eta / eta_scale``).

    Parameters
    ----------
    env: the merge environment (possibly wrapped, e.g. by the shield).
    risk: a fixed risk preference in [0, 100] %; eta from ``cost_limit(rho, risk)``.
    risk_range: when ``risk`` is None and ``eta`` is None, risk is drawn per episode
        uniformly from this range (seeded by the reset seed).
    eta: a fixed cost limit (overrides risk).
    eta_scale: the divisor of the feature (the fuzzy output universe is [0, 0.1]).
    """

    def __init__(self, env, risk: float | None = None, risk_range: tuple[float, float] = (0.0, 100.0),
                 eta: float | None = None, eta_scale: float = 0.1):
        gym.utils.RecordConstructorArgs.__init__(self, risk=risk, risk_range=risk_range, eta=eta,
                                                 eta_scale=eta_scale)
        gym.ObservationWrapper.__init__(self, env)
        if risk is not None:
            check_risk(risk)
        lo, hi = risk_range
        if not 0.0 <= lo <= hi <= 100.0:
            raise ValueError(f"risk_range={risk_range!r} must lie in [0, 100] with low <= high")
        if eta is not None and not 0.0 <= float(eta) <= eta_scale:
            raise ValueError(f"eta={eta!r} must be in [0, {eta_scale}]")
        self.risk, self.risk_range, self.fixed_eta, self.eta_scale = risk, (lo, hi), eta, eta_scale
        box = env.observation_space
        self.observation_space = spaces.Box(np.append(box.low, -1.0).astype(np.float32),
                                            np.append(box.high, 1.0).astype(np.float32), dtype=np.float32)
        self._rng = np.random.default_rng(0)
        self.eta = 0.0
        self.episode_risk = None

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), 0x5EED])
        obs, info = self.env.reset(seed=seed, options=options)
        rho = float(info["rho"])
        if self.fixed_eta is not None:
            self.eta, self.episode_risk = float(self.fixed_eta), None
        else:
            self.episode_risk = float(self.risk if self.risk is not None else self._rng.uniform(*self.risk_range))
            self.eta = CostLimitRule(risk=self.episode_risk).eta(rho)
        info = dict(info, eta=self.eta, risk=self.episode_risk)
        return self.observation(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.observation(obs), reward, terminated, truncated, dict(info, eta=self.eta, risk=self.episode_risk)

    def observation(self, observation):
        return with_eta(observation, self.eta, self.eta_scale)


def with_eta(observation, eta: float, eta_scale: float = 0.1) -> np.ndarray:
    """The observation a risk-conditioned policy sees: ``observation`` with ``eta / eta_scale`` appended."""
    return np.append(observation, np.float32(eta / eta_scale)).astype(np.float32)
