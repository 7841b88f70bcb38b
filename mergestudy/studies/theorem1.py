"""Theorem 1 of the paper, checked by Monte Carlo: does a shielded action cost less?

**Theorem 1 (paper §V-B).** If the shield replaces the agent's action ``a`` by
``a_safe``, then ``Q_c(s, a_safe) < Q_c(s, a)``. The proof assumes what makes the
sum positive (a lower immediate cost, and lower costs along the shielded path),
so whether it holds is a property of the rules, the predictor, the traffic and the
policy that follows. :func:`check_theorem1` measures it: it samples states where a
shield intervenes, takes the raw and the safe action there, follows the same
shielded policy to the end of the episode several times, and compares the mean
discounted costs; :func:`mergelab.core.intervals.wilson_interval` gives the interval of the
fraction of states where the claim holds.

Any shield of the simulation layer can be checked: the paper's rules
(:class:`mergelab.sim.shield.ShieldWrapper` with the ``mpc`` or ``simple``
predictor) or the horizon shield (:class:`mergelab.sim.horizon_shield.HorizonShieldWrapper`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field
from typing import Callable

import gymnasium as gym
import numpy as np

from mergelab.core import actions as A
from mergelab.core.checks import check_integer, check_number
from mergelab.core.intervals import wilson_interval
from mergelab.sim.horizon_shield import HorizonOptions, wrap_shield
from mergelab.sim.shield import ShieldParams
from mergelab.sim.shield_names import PREDICTORS, SHIELDS


@dataclass
class Theorem1State:
    """Monte-Carlo estimates at one state where the shield intervened.

    ``q_raw[j]``, ``q_safe[j]``: discounted cost of rollout ``j`` after taking the
    raw / safe action and then following the shielded policy (rollout ``j`` of
    both uses the same policy seed). ``c_raw``, ``c_safe``: the immediate costs.
    """

    episode_seed: int
    step: int
    situation: int | str
    raw: int
    safe: int
    q_raw: np.ndarray
    q_safe: np.ndarray
    c_raw: float
    c_safe: float

    @property
    def q_raw_mean(self) -> float:
        return float(np.mean(self.q_raw))

    @property
    def q_safe_mean(self) -> float:
        return float(np.mean(self.q_safe))

    @property
    def diff_se(self) -> float:
        """Standard error of the paired difference ``q_raw - q_safe``."""
        d = self.q_raw - self.q_safe
        return float(np.std(d, ddof=1) / math.sqrt(len(d))) if len(d) > 1 else float("nan")

    def as_row(self) -> dict:
        return {"episode_seed": self.episode_seed, "step": self.step, "situation": self.situation,
                "raw": A.ACTION_NAMES[self.raw], "safe": A.ACTION_NAMES[self.safe],
                "Qc_raw": self.q_raw_mean, "Qc_safe": self.q_safe_mean, "diff_se": self.diff_se,
                "c_raw": self.c_raw, "c_safe": self.c_safe, "holds": self.q_safe_mean < self.q_raw_mean}


@dataclass
class Theorem1Result:
    """The check's outcome: per-state estimates and the fraction where ``Q_c(s, a_safe) < Q_c(s, a_raw)``.

    ``ci`` is the Wilson score interval of ``fraction`` at ``confidence`` over the
    sampled states. ``n_equal`` states have equal estimates (the strict claim fails
    there too). ``immediate_fraction``: states where the proof's assumption
    ``c(s, a_safe) < c(s, a_raw)`` holds.
    """

    states: list[Theorem1State]
    fraction: float
    ci: tuple[float, float]
    n_lower: int
    n_equal: int
    n_higher: int
    immediate_fraction: float
    settings: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return len(self.states)

    def rows(self) -> list[dict]:
        return [s.as_row() for s in self.states]


def _replay(env_fn, wrap, seed, prefix):
    """A fresh shielded env (``wrap(env_fn())``), reset with ``seed``, driven through the recorded raw actions.

    The environment is deterministic given the seed and the actions, and a fresh
    one has a fresh MPC (its warm start is part of the state), so this rebuilds
    the very state the original episode reached, solver state included.
    """
    env = wrap(env_fn())
    env.reset(seed=seed)
    for a in prefix:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            raise RuntimeError(f"replay of seed {seed} ended before step {len(prefix)}: is the env deterministic?")
    return env


def _rollout(env: gym.Wrapper, raw: int, first: int, policy, gamma: float, max_steps: int) -> tuple[float, float]:
    """Discounted cost of executing ``first`` now (the shield sees ``raw``, as in the original
    episode, but is overruled), then the shielded ``policy``. Returns ``(Q, immediate cost)``."""
    base = env.unwrapped
    env.shield.decide(base, raw)  # the same solver calls as the original step, so both branches start alike
    _, _, terminated, truncated, info = env.env.step(first)
    c0 = float(info["cost"])
    q, discount, steps = c0, 1.0, 1
    while not (terminated or truncated) and steps < max_steps:
        _, _, terminated, truncated, info = env.step(policy(base))
        discount *= gamma
        q += discount * float(info["cost"])
        steps += 1
    return q, c0


def check_theorem1(env_fn: Callable[[], gym.Env], policy: Callable[[int], Callable], n_states: int = 20,
                   n_rollouts: int = 8, gamma: float = 0.99, seed: int = 0, *, predictor: str = "mpc",
                   params: ShieldParams | None = None, max_episodes: int | None = None,
                   confidence: float = 0.95, max_steps: int = 1000, branch: str = "auto",
                   shield: str | None = None, options: HorizonOptions | None = None) -> Theorem1Result:
    """Monte-Carlo check of Theorem 1: ``Q_c(s, a_safe) < Q_c(s, a_raw)`` where the shield intervenes.

    States: episodes ``seed, seed + 1, ...`` of the shielded policy; from each
    episode with at least one intervention one intervention state is drawn at
    random (so the states are independent), until ``n_states`` are found or
    ``max_episodes`` (default ``20 * n_states``) have run. At each state both
    actions are taken ``n_rollouts`` times and the shielded policy followed to the
    episode's end; ``Q_c`` is the mean discounted cost.

    Parameters
    ----------
    env_fn : callable returning a fresh ``OnRampMergeEnv`` (deterministic given the seed).
    policy : factory ``seed -> (policy(unwrapped_env) -> action)``, e.g.
        :func:`mergelab.agents.policies.random_policy`; rollout ``j`` of the raw and of the
        safe branch get the same seed (common random numbers).
    n_states, n_rollouts : budget.
    gamma : discount in (0, 1].
    seed : first episode seed; also seeds the state draw and the rollout seeds.
    predictor, params : the paper's shield, used when ``shield`` is None.
    confidence : level of the Wilson interval.
    max_steps : bound on the decisions of one rollout.
    branch : "auto", "copy" or "replay": how to return to a state. The state is always
        first rebuilt by re-simulating from the seed with the recorded actions (exact).
        "replay" does that again for every rollout (always works); "copy" deep-copies
        the rebuilt env for each rollout (faster; an MPC copies by configuration, so
        the copies' OSQP solvers start without the original's warm start, a
        difference within the solver tolerance, the same for both branches);
        "auto" copies when the env can be copied and replays otherwise.
    shield : None (the paper's rules with ``predictor``), or one of :data:`~mergelab.sim.shield_names.SHIELDS`:
        "mpc" / "simple" (the paper's rules with that predictor and ``params``) or
        "horizon" (:class:`~mergelab.sim.horizon_shield.HorizonShieldWrapper` with ``options``).
    options : the horizon shield's options (default ``HorizonOptions()``).

    Returns
    -------
    Theorem1Result
    """
    check_integer("n_states", n_states, 1)
    check_integer("n_rollouts", n_rollouts, 1)
    check_number("gamma", gamma, 0, 1, open_low=True, expected="a number in (0, 1]")
    if branch not in ("auto", "copy", "replay"):
        raise ValueError(f"branch={branch!r}: expected 'auto', 'copy' or 'replay'")
    if predictor not in PREDICTORS:
        raise ValueError(f"predictor={predictor!r}: expected one of {list(PREDICTORS)}")
    if shield is not None and shield not in SHIELDS:
        raise ValueError(f"shield={shield!r}: expected None or one of {list(SHIELDS)}")
    name = predictor if shield is None else shield
    def wrap(env):
        return wrap_shield(env, name, params=params, options=options)

    max_episodes = 20 * n_states if max_episodes is None else int(max_episodes)
    rng = np.random.default_rng(seed)
    states: list[Theorem1State] = []
    copyable = branch != "replay"
    for k in range(max_episodes):
        if len(states) >= n_states:
            break
        drawn = _draw_state(env_fn, wrap, policy, seed + k, max_steps, rng)
        if drawn is None:
            continue
        raws, step, raw, safe, situation = drawn
        at_state = _replay(env_fn, wrap, seed + k, raws[:step])
        if copyable:
            try:
                copy.deepcopy(at_state)
            except TypeError:
                if branch == "copy":
                    raise ValueError("branch='copy': this environment cannot be deep-copied; "
                                     "use branch='replay' or 'auto'") from None
                copyable = False
        q = {raw: np.empty(n_rollouts), safe: np.empty(n_rollouts)}
        c0 = {}
        for j in range(n_rollouts):
            rollout_seed = int(rng.integers(2**31))
            for first in (raw, safe):
                start = copy.deepcopy(at_state) if copyable else _replay(env_fn, wrap, seed + k, raws[:step])
                q[first][j], c0[first] = _rollout(start, raw, first, policy(rollout_seed), gamma, max_steps)
        states.append(Theorem1State(episode_seed=seed + k, step=step, situation=situation, raw=raw, safe=safe,
                                    q_raw=q[raw], q_safe=q[safe], c_raw=c0[raw], c_safe=c0[safe]))
    if not states:
        raise ValueError(f"the shield never intervened in {max_episodes} episodes (max_episodes={max_episodes})")
    lower = sum(s.q_safe_mean < s.q_raw_mean for s in states)
    equal = sum(s.q_safe_mean == s.q_raw_mean for s in states)
    n = len(states)
    settings = {"n_states": n_states, "n_rollouts": n_rollouts, "gamma": gamma, "seed": seed,
                "shield": name, "predictor": "mpc" if name == "horizon" else name, "confidence": confidence,
                "branch": branch}
    if name == "horizon":
        settings["options"] = asdict(options or HorizonOptions())
    else:
        settings["params"] = asdict(params or ShieldParams())
    return Theorem1Result(states=states, fraction=lower / n, ci=wilson_interval(lower, n, confidence),
                          n_lower=lower, n_equal=equal, n_higher=n - lower - equal,
                          immediate_fraction=sum(s.c_safe < s.c_raw for s in states) / n, settings=settings)


def _draw_state(env_fn, wrap, policy, ep_seed: int, max_steps: int, rng: np.random.Generator):
    """One shielded episode; ``(raw actions, step, raw, safe, situation)`` of one intervention drawn at
    random, or None when the shield never intervened."""
    env = wrap(env_fn())
    env.reset(seed=ep_seed)
    pol = policy(ep_seed)
    raws, hits, done = [], [], False
    while not done and len(raws) < max_steps:
        a = A.as_index(pol(env.unwrapped))
        _, _, te, tr, info = env.step(a)
        if info["shield"]["situation"] is not None:
            hits.append((len(raws), a, info["shield"]["executed"], info["shield"]["situation"]))
        raws.append(a)
        done = te or tr
    if not hits:
        return None
    return (raws, *hits[int(rng.integers(len(hits)))])


__all__ = ["Theorem1Result", "Theorem1State", "check_theorem1"]
