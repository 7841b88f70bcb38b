"""Evaluating a driving policy over fixed episodes (paper §VI, Tables II–V; docs/modelling.md#evaluation).

Every policy, trained or hand-written, is run by the same code: episode ``i``
is reset with seed ``seed_base + i`` (the same scenes for every policy), the
trained policy acts greedily (its most probable action) unless asked to sample,
and the method's own shield is in the loop by default. The metrics:

=============================  ======================================================
``success_rate``               % of episodes with ``info["success"]`` (goal reached,
                               no collision, episode cost < 0.5)
``collision_rate``             fraction of episodes that ended in a collision
``average_cost``               mean undiscounted episode cost ``sum_t c_t``
``average_time``               mean duration [s] of the *successful* episodes
                               (start to goal); ``None`` if there were none
``average_time_to_merge``      mean time [s] from the start to the first decision
                               that ends on the main lane, successful episodes (the
                               paper's definition of its time column)
``average_reward``             mean undiscounted episode return ``sum_t r_t``
``interventions_per_episode``  mean number of decisions the shield replaced
=============================  ======================================================

``interventions_by_situation`` counts the interventions of all episodes by the
situation that fired (the paper's rules 1-3, or the horizon shield's named
situations), and ``no_safe_action`` the decisions where the horizon shield found
no safe action and executed the least unsafe one.

Trained policies of every method (SACD variants, Dueling DQN, PPO) are read from
the same ``policy.pt`` format; the Lattice planner (``--agent lattice``) is
evaluated by the same loop, and its report adds ``planning_time_ms``: the wall
time of each planning decision (mean, median, p95, max over all decisions of
all episodes) and the decisions with no feasible candidate (``fallbacks``).
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from mergelab.training import checkpoint as ckpt
from mergelab.core.checks import check_integer
from mergelab.core.eta import CostLimitRule, check_risk
from mergelab.training.config import SHIELD_CHOICES
from mergelab.training.methods import AGENTS, get_method, make_agent_policy
from mergelab.sim.eta_observation import with_eta
from mergelab.sim.density import parse_density
from mergelab.sim.factory import make_env
from mergelab.training.seeds import FINAL_EVAL_SEED_BASE
from mergelab.training.run_files import POLICY_FILE

EVALUATION_METRICS = ("success_rate", "collision_rate", "average_cost", "average_time", "average_reward",
                      "interventions_per_episode")
"""The metrics every evaluation report holds (the table in the module docstring)."""


@dataclass
class LoadedPolicy:
    """A trained policy read from ``policy.pt`` (or a ``checkpoint.pt``) and its metadata."""

    network: torch.nn.Module
    meta: dict
    path: Path
    obs_dim: int | None = None
    """Observation size (default: the network's ``obs_dim``)."""

    def __post_init__(self) -> None:
        if self.obs_dim is None:
            self.obs_dim = int(self.network.obs_dim)

    @property
    def method(self) -> str:
        return self.meta.get("method", "?")

    @property
    def shield(self) -> str | None:
        """The method's own shield predictor (None: no shield)."""
        return self.meta.get("shield")

    def act(self, obs: np.ndarray, greedy: bool = True, generator: torch.Generator | None = None) -> int:
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(1, -1)
        if x.shape[1] != self.obs_dim:
            raise ValueError(f"observation has {x.shape[1]} features; the policy in {self.path} expects "
                             f"{self.obs_dim}")
        with torch.no_grad():
            if greedy:
                return int(self.network.greedy(x)[0])
            if not hasattr(self.network, "sample"):
                raise ValueError(f"{self.path}: method {self.method!r} has a greedy policy only; evaluate it "
                                 "without --stochastic")
            return int(self.network.sample(x, generator)[0])


def rebuild_policy(state: dict) -> torch.nn.Module:
    """The policy network of any method from its ``policy_state()`` (dispatch on its ``"format"``).

    Raises
    ------
    ValueError
        If the format is unknown or the weights do not fit the shapes.
    """
    from mergelab.agents import load_policy
    from mergelab.agents import dqn, ppo, sacd

    loaders = {sacd.POLICY_FORMAT: load_policy, dqn.DQN_POLICY_FORMAT: dqn.load_q_policy,
               ppo.PPO_POLICY_FORMAT: ppo.load_ppo_policy}
    fmt = state.get("format") if isinstance(state, dict) else None
    if fmt not in loaders:
        raise ValueError(f"policy format={fmt!r}; expected one of {list(loaders)}")
    return loaders[fmt](state)


METHOD_ENV_KEYS = ("shield_sigma",)
"""Environment settings a policy was trained with that belong to the *method*, not to the test: the
shield's own look-ahead (``shield_sigma``). :func:`evaluate` applies them, so that a policy is tested behind
the shield it was trained behind; every other setting (traffic, the cost's ``sigma``) is the test's."""


def load_policy_file(path: str | os.PathLike, method: str | None = None) -> LoadedPolicy:
    """Read a trained policy from ``policy.pt`` or ``checkpoint.pt`` (or a run directory).

    Parameters
    ----------
    path : path-like
        A file written by ``mergelab train``; a directory means its ``policy.pt``.
    method : str, optional
        If given, the file must hold this method (e.g. ``"sacd-lag-tm"``).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If it is truncated or corrupt, not a mergelab policy or checkpoint, from another
        method, or its weights do not fit its shapes.
    """
    path = Path(path)
    if path.is_dir():
        path = path / POLICY_FILE
    obj = ckpt.load(path, (ckpt.POLICY_KIND, ckpt.CHECKPOINT_KIND), method=method)
    try:
        network = rebuild_policy(obj["policy"])
    except (KeyError, ValueError, TypeError, RuntimeError) as err:  # e.g. a state_dict that is not a dict
        raise ValueError(f"{path}: the policy inside cannot be rebuilt: {err}") from None
    if not all(bool(torch.isfinite(t).all()) for t in network.state_dict().values()):
        raise ValueError(f"{path}: the policy's weights are not all finite (NaN or inf)")
    meta = {k: v for k, v in obj.items() if k in ("method", "label", "shield", "obs_dim", "n_actions",
                                                   "hidden_sizes", "eta_rule", "density", "seed", "env_steps",
                                                   "episodes", "wall_time", "commit", "date", "risk_conditioned")}
    env = obj.get("env")
    method_env = {k: v for k, v in env.items() if k in METHOD_ENV_KEYS} if isinstance(env, dict) else {}
    if method_env:
        meta["method_env"] = method_env
    if isinstance(env, dict) and isinstance(env.get("cost"), dict) and env["cost"]:
        meta["trained_cost"] = dict(env["cost"])  # the cost it learned to keep (e.g. with c_h); evaluations keep the paper's
    meta["risk_conditioned"] = bool(meta.get("risk_conditioned", False))
    if "conditioning" in obj["policy"]:
        meta["conditioning"] = obj["policy"]["conditioning"]
    if obj["kind"] == ckpt.CHECKPOINT_KIND:
        meta["shield"] = obj["shield"] if "shield" in obj else get_method(obj["method"]).shield
    return LoadedPolicy(network, meta, path, int(obj["policy"]["obs_dim"]))


def conditioning_for(loaded: LoadedPolicy, risk: float | None) -> dict | None:
    """The eta-observation wrapper arguments a policy needs at a risk level (None: it does not see eta).

    Raises
    ------
    ValueError
        If a risk-conditioned policy is given no ``risk``, or ``risk`` is outside [0, 100].
    """
    if risk is not None:
        check_risk(risk)
    if not loaded.meta.get("risk_conditioned"):
        return None
    if risk is None:
        raise ValueError(f"{loaded.path} holds a risk-conditioned policy: give the user's risk preference "
                         "(--risk R, a number in [0, 100])")
    scale = loaded.meta.get("conditioning", {}).get("eta_scale", 0.1)
    return {"risk": float(risk), "eta_scale": scale}


def load_policy_fn(path: str | os.PathLike | LoadedPolicy, greedy: bool = True, seed: int = 0,
                   risk: float | None = None) -> Callable:
    """``policy(unwrapped_env) -> action`` for a trained policy file, or for one already loaded with
    :func:`load_policy_file` (used by ``mergelab render`` and the risk dial).

    The observation is computed from the environment (``env.observation_type.observe()``); a
    risk-conditioned policy gets ``eta / 0.1`` appended, eta = ``cost_limit(env.rho, risk)``.

    The function drives whatever environment its caller builds. Its ``env_config`` attribute holds the
    method's part of the training environment (:data:`METHOD_ENV_KEYS`, e.g. the shield's own
    look-ahead); pass it into the environment's config, as ``mergelab render`` and the risk dial do, to
    drive the policy behind the shield it was trained behind.
    """
    loaded = path if isinstance(path, LoadedPolicy) else load_policy_file(path)
    cond = conditioning_for(loaded, risk)
    gen = torch.Generator().manual_seed(int(seed))

    def policy(env) -> int:
        obs = env.observation_type.observe()
        if cond is not None:
            obs = with_eta(obs, CostLimitRule(risk=cond["risk"]).eta(env.rho), cond["eta_scale"])
        return loaded.act(obs, greedy=greedy, generator=gen)

    policy.__name__ = f"trained_{loaded.method}"
    policy.env_config = dict(loaded.meta.get("method_env", {}))
    return policy


def resolve_shield(shield: str, default: str | None) -> str | None:
    """``"auto"`` -> the method's own shield ``default``; ``"none"`` -> None; else the predictor name."""
    if shield not in SHIELD_CHOICES:
        raise ValueError(f"shield={shield!r}; expected one of {list(SHIELD_CHOICES)}")
    if shield == "auto":
        return default
    return None if shield == "none" else shield


def run_episodes(policy: Callable, density="medium", episodes: int = 400, seed_base: int = FINAL_EVAL_SEED_BASE,
                 shield: str | None = None, env_config: dict | None = None, progress: bool = False,
                 conditioning: dict | None = None) -> list[dict]:
    """Run ``policy(obs, unwrapped_env) -> action`` for ``episodes`` episodes with seeds ``seed_base + i``.

    Returns one dict per episode: ``seed, return, cost, success, crashed, merged, time, steps,
    interventions``.
    """
    from tqdm.auto import tqdm

    episodes = check_integer("episodes", episodes, 1)
    env = make_env(density, env_config, shield, conditioning)
    base = env.unwrapped
    rows = []
    for i in tqdm(range(int(episodes)), disable=not progress or not sys.stderr.isatty(), unit="episode"):
        obs, info = env.reset(seed=int(seed_base) + i)
        ret = cost = 0.0
        steps = interventions = 0
        by_situation: dict[str, int] = {}  # interventions per shield situation (its name or number, as text)
        no_safe = 0  # decisions where the horizon shield found no safe action
        done, merge_time = False, None
        while not done:
            obs, r, terminated, truncated, info = env.step(policy(obs, base))
            if merge_time is None and info["merged"]:
                merge_time = float(info["time"])  # the first decision that ends on the main lane
            ret += float(r)
            cost += float(info["cost"])
            s = info.get("shield")
            interventions += int(bool(s) and s["situation"] is not None)
            if s and s["situation"] is not None:
                by_situation[str(s["situation"])] = by_situation.get(str(s["situation"]), 0) + 1
            no_safe += int(bool(s) and bool(s.get("unavoidable", False)))
            steps += 1
            done = terminated or truncated
        rows.append({"seed": int(seed_base) + i, "return": ret, "cost": cost, "success": bool(info["success"]),
                     "crashed": bool(info["crashed"]), "merged": bool(info["merged"]), "time": float(info["time"]),
                     "time_to_merge": merge_time, "merge_headway": _finite_or_none(info.get("merge_headway")), "steps": steps,
                     "interventions": interventions, "rho": float(info["rho"]),
                     "interventions_by_situation": by_situation, "no_safe_action": no_safe,
                     **({"eta": float(info["eta"])} if "eta" in info else {})})
    env.close()
    return rows


def situation_totals(rows: list[dict]) -> dict[str, int]:
    """Interventions of all episodes per shield situation (``"1"``, ``"2"``, ``"3"`` for the paper's rules,
    ``"merge"``, ``"rear"``, ``"front"``, ``"obstacle"``, ``"unexpected"`` for the horizon shield), sorted."""
    totals: dict[str, int] = {}
    for r in rows:
        for k, n in r.get("interventions_by_situation", {}).items():
            totals[str(k)] = totals.get(str(k), 0) + int(n)
    return dict(sorted(totals.items()))


def _finite_or_none(x) -> float | None:
    """``x`` as a float, or None where it is missing or infinite (no car ahead or behind): JSON holds no inf."""
    return float(x) if x is not None and np.isfinite(x) else None


def _finite_mean(values) -> float | None:
    """Mean of the finite numbers among ``values`` (None, and a merge with no car ahead or behind, left out)."""
    v = [float(x) for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else None


def metrics(rows: list[dict]) -> dict:
    """docs/modelling.md#evaluation metrics from :func:`run_episodes` rows (see the module docstring)."""
    if not rows:
        raise ValueError("no episodes to summarise")
    succ = [r for r in rows if r["success"]]
    mean = lambda k, rs=rows: float(np.mean([r[k] for r in rs]))  # noqa: E731
    return {
        "success_rate": 100.0 * len(succ) / len(rows),
        "collision_rate": mean("crashed"),
        "average_cost": mean("cost"),
        "average_time": mean("time", succ) if succ else None,
        "average_time_to_merge": mean("time_to_merge", succ) if succ else None,
        "average_merge_headway": _finite_mean([r.get("merge_headway") for r in succ]),
        "average_reward": mean("return"),
        "interventions_per_episode": mean("interventions"),
        "interventions_by_situation": situation_totals(rows),
        "no_safe_action": int(sum(r.get("no_safe_action", 0) for r in rows)),
        "merge_rate": mean("merged"),
        "episodes": len(rows),
    }


def evaluate(policy: str | os.PathLike | None = None, agent: str | None = None, density="medium",
             episodes: int = 400, seed_base: int = FINAL_EVAL_SEED_BASE, stochastic: bool = False,
             shield: str = "auto", method: str | None = None, progress: bool = False,
             risk: float | None = None) -> dict:
    """Evaluate a trained policy file (``policy``) or a hand-written ``agent``; returns the report dict.

    Parameters
    ----------
    policy : path-like, optional
        ``policy.pt`` / ``checkpoint.pt`` from ``mergelab train``.
    agent : str, optional
        One of :data:`AGENTS` instead of a file.
    density : "low", "medium", "high" or a float rho
    episodes, seed_base : episode ``i`` uses seed ``seed_base + i``.
    stochastic : sample from pi instead of acting greedily (seeded by ``seed_base``).
    shield : one of :data:`~mergelab.training.config.SHIELD_CHOICES`: "auto" (the method's own; none for
        hand-written agents), "none", or a shield by name.
    method : if given, the policy file must hold this method.
    risk : the user's risk preference [%]; required by a risk-conditioned policy (its eta input is
        ``cost_limit(rho, risk)`` of each episode), recorded for the others.

    Raises
    ------
    ValueError, FileNotFoundError
        Bad arguments, or a missing / truncated / wrong-kind / wrong-method file.
    """
    if (policy is None) == (agent is None):
        raise ValueError("give exactly one of policy (a trained policy file) and agent "
                         f"(one of {list(AGENTS)}); got policy={policy!r}, agent={agent!r}")
    density = parse_density(density)
    seed_base = check_integer("seed_base", seed_base, 0)
    conditioning = None
    if policy is not None:
        loaded = load_policy_file(policy, method=method)
        conditioning = conditioning_for(loaded, risk)
        gen = torch.Generator().manual_seed(int(seed_base))
        fn = lambda obs, env: loaded.act(obs, greedy=not stochastic, generator=gen)  # noqa: E731
        used_shield = resolve_shield(shield, loaded.shield)
        who = {"policy": str(policy), "method": loaded.method, "policy_meta": loaded.meta}
    else:
        hw = make_agent_policy(agent, seed=int(seed_base))
        fn = lambda obs, env: hw(env)  # noqa: E731
        used_shield = resolve_shield(shield, None)
        who = {"agent": agent, "method": agent}
    t0 = time.perf_counter()
    method_env = loaded.meta.get("method_env") if policy is not None else None
    if method_env:
        who["env"] = dict(method_env)
    rows = run_episodes(fn, density, episodes, seed_base, used_shield, env_config=method_env or None,
                        progress=progress, conditioning=conditioning)
    wall = time.perf_counter() - t0
    if agent is not None and hasattr(hw, "timing"):  # a planner: its time per decision is part of the result
        who["planning_time_ms"] = planning_time_ms(hw)
    if risk is not None:
        who["risk"] = float(risk)
    return {**who, "density": density, "episodes": int(episodes), "seed_base": int(seed_base),
            "greedy": not stochastic, "shield": used_shield or "none", "metrics": metrics(rows),
            "command": ckpt.invocation(), "commit": ckpt.git_commit(),
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "wall_time_s": wall,
            "cores": os.cpu_count(), "torch_threads": torch.get_num_threads(), "per_episode": rows}


def planning_time_ms(planner) -> dict:
    """A planner's time per decision in milliseconds: ``n, mean, median, p95, max`` (and ``fallbacks``)."""
    t = planner.timing()
    out = {"n": int(t["n"]), **{k: 1e3 * float(t[k]) for k in ("mean", "median", "p95", "max")}}
    if hasattr(planner, "fallbacks"):
        out["fallbacks"] = int(planner.fallbacks)
    return out


def format_report(report: dict) -> str:
    """The metrics as a few readable lines."""
    m = report["metrics"]
    t = "n/a" if m["average_time"] is None else f"{m['average_time']:.2f} s"
    tm = m.get("average_time_to_merge")
    tm = "n/a" if tm is None else f"{tm:.2f} s"
    return (f"{report['method']} on {report['density']} density, {m['episodes']} episodes "
            f"(seeds {report['seed_base']}..{report['seed_base'] + m['episodes'] - 1}, "
            f"{'greedy' if report['greedy'] else 'stochastic'}, shield {report['shield']}):\n"
            f"  success rate   {m['success_rate']:6.1f} %\n"
            f"  collision rate {m['collision_rate']:8.3f}\n"
            f"  average cost   {m['average_cost']:8.3f}\n"
            f"  average time   {t:>8s}  (start to goal, successful episodes)\n"
            f"  time to merge  {tm:>8s}  (start to the main lane, successful episodes)\n"
            f"  average reward {m['average_reward']:8.2f}\n"
            f"  interventions  {m['interventions_per_episode']:8.2f} per episode\n"
            f"  wall time      {report['wall_time_s']:8.1f} s"
            + ("" if "risk" not in report else f"\n  risk           {report['risk']:8.1f} %"
               + ("" if "eta" not in report["per_episode"][0] else
                  f"  (eta {min(r['eta'] for r in report['per_episode']):.4f}..."
                  f"{max(r['eta'] for r in report['per_episode']):.4f} over the episodes)"))
            + ("" if "planning_time_ms" not in report else
               "\n  planning time  {mean:8.1f} ms mean, {median:.1f} ms median, {p95:.1f} ms p95, {max:.1f} ms max "
               "per decision ({n} decisions)".format(**report["planning_time_ms"])))
