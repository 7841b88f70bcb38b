"""The shields side by side: collision rates of a policy and the Theorem 1 check, with intervals.

Two measurements, each a function returning rows (and printing them from the
command line):

* :func:`collision_table`: a hand-written agent (default the random policy)
  evaluated by :func:`mergelab.training.evaluation.evaluate` on the fixed evaluation
  seeds, with no shield, the paper's shield (``mpc`` and ``simple`` predictors) and
  the horizon shield; the collision rate with its Wilson interval and the
  interventions per situation;
* :func:`theorem1_table`: :func:`mergestudy.studies.theorem1.check_theorem1` for each
  shield, with lesson 05's settings by default (random policy, medium density,
  100 states, 8 rollouts, gamma = 0.99, seed 0), and the fraction per situation.

Run as ``mergelab shields collisions|theorem1 [--agent A] [--json PATH.json [--readme FILE]]``
(:mod:`mergestudy.commands.shields`): with ``--json`` the rows and their provenance go to ``PATH.json`` and
the table (:func:`collisions_markdown`, :func:`theorem1_markdown`) to ``PATH.md``, which ``--readme`` quotes.
"""

from __future__ import annotations

import time
from pathlib import Path

from mergelab.training.checkpoint import atomic_write_json
from mergelab.training.evaluation import evaluate
from mergelab.training.seeds import FINAL_EVAL_SEED_BASE
from mergelab.sim.shield_names import PREDICTORS, SHIELDS
from mergelab.core.intervals import wilson_interval
from mergestudy.studies.theorem1 import check_theorem1

COLLISION_SHIELDS = ("none", *SHIELDS)
"""No shield and every shield, compared by collisions."""
THEOREM1_SHIELDS = ("mpc", "horizon")
"""The paper's shield with its own (MPC) prediction and the horizon shield, compared on Theorem 1."""


def collision_table(shields=COLLISION_SHIELDS, agent: str = "random", density="medium", episodes: int = 200,
                    seed_base: int = FINAL_EVAL_SEED_BASE, confidence: float = 0.95) -> list[dict]:
    """One row per shield: collision and success rates of ``agent`` over the evaluation episodes.

    Each row: ``shield, episodes, collisions, collision_rate, collision_ci`` (Wilson), ``success_rate``,
    ``interventions_per_episode``, ``interventions_by_situation``, ``no_safe_action``, ``wall_time_s``.
    """
    rows = []
    for shield in shields:
        report = evaluate(agent=agent, density=density, episodes=episodes, seed_base=seed_base, shield=shield)
        m = report["metrics"]
        k = int(sum(r["crashed"] for r in report["per_episode"]))
        rows.append({"shield": shield, "agent": agent, "density": density, "episodes": episodes,
                     "seed_base": seed_base, "collisions": k, "collision_rate": k / episodes,
                     "collision_ci": wilson_interval(k, episodes, confidence), "success_rate": m["success_rate"],
                     "interventions_per_episode": m["interventions_per_episode"],
                     "interventions_by_situation": m.get("interventions_by_situation", {}),
                     "no_safe_action": m.get("no_safe_action", 0), "wall_time_s": report["wall_time_s"]})
    return rows


def theorem1_table(shields=THEOREM1_SHIELDS, density="medium", n_states: int = 100, n_rollouts: int = 8,
                   gamma: float = 0.99, seed: int = 0, agent: str = "random",
                   max_episodes: int | None = None) -> list[dict]:
    """One row per shield: the Theorem 1 fraction, its Wilson interval and the fraction per situation, for
    ``agent`` (one of :data:`mergelab.training.methods.AGENTS`; each episode and rollout gets the agent's
    policy for its seed) and at most ``max_episodes`` episodes to find the states (default 20 per state)."""
    import gymnasium as gym

    import mergelab  # noqa: F401  (registers the environment)
    from mergelab.training.methods import make_agent_policy

    make_agent_policy(agent)  # an unknown name is refused here, before any episode

    def policy(episode_seed: int):
        return make_agent_policy(agent, episode_seed)

    def make_env():
        return gym.make("mergelab/OnRampMerge-v0", config={"density": density})

    rows = []
    for shield in shields:
        t0 = time.perf_counter()
        res = check_theorem1(make_env, policy, n_states=n_states, n_rollouts=n_rollouts, gamma=gamma,
                             seed=seed, shield=shield, max_episodes=max_episodes)
        by: dict[str, list[int]] = {}
        for r in res.rows():
            holds_total = by.setdefault(str(r["situation"]), [0, 0])
            holds_total[0] += int(r["holds"])
            holds_total[1] += 1
        rows.append({"shield": shield, "agent": agent, "density": density, "n_states": res.n_states,
                     "n_rollouts": n_rollouts, "max_episodes": max_episodes,
                     "gamma": gamma, "seed": seed, "fraction": res.fraction, "ci": res.ci, "n_lower": res.n_lower,
                     "n_equal": res.n_equal, "n_higher": res.n_higher,
                     "immediate_fraction": res.immediate_fraction,
                     "by_situation": {k: {"holds": h, "states": n} for k, (h, n) in sorted(by.items())},
                     "wall_time_s": time.perf_counter() - t0})
    return rows


def format_collisions(rows: list[dict]) -> str:
    lines = [f"{'shield':>8} {'collision rate':>15} {'95 % interval':>16} {'success':>8} {'interv./ep':>10}  "
             "by situation"]
    for r in rows:
        lo, hi = r["collision_ci"]
        lines.append(f"{r['shield']:>8} {r['collision_rate']:15.3f} {f'[{lo:.3f}, {hi:.3f}]':>16} "
                     f"{r['success_rate']:7.1f}% {r['interventions_per_episode']:10.2f}  "
                     f"{r['interventions_by_situation']} no safe action: {r['no_safe_action']}")
    return "\n".join(lines)


def format_theorem1(rows: list[dict]) -> str:
    lines = []
    for r in rows:
        lo, hi = r["ci"]
        per = ", ".join(f"{k}: {v['holds']}/{v['states']}" for k, v in r["by_situation"].items())
        lines.append(f"{r['shield']:>8}: Q_c(s, a_safe) < Q_c(s, a_raw) at {r['n_lower']}/{r['n_states']} = "
                     f"{r['fraction']:.2f} [{lo:.2f}, {hi:.2f}]; immediate cost lower at "
                     f"{r['immediate_fraction']:.2f}; per situation {per} ({r['wall_time_s']:.0f} s)")
    return "\n".join(lines)


def shield_label(shield: str) -> str:
    """How a table names a shield: the paper's shield by its predictor, the others by their names."""
    return f"paper, `{shield}` predictor" if shield in PREDICTORS else shield


def collisions_markdown(doc: dict) -> str:
    """A collisions report (``{"command", "date", ..., "rows"}``) as a Markdown table with the command beside it."""
    rows = doc["rows"]
    r0 = rows[0]
    lines = [f"{r0['episodes']} {r0['density']}-density episodes of the `{r0['agent']}` agent on the evaluation "
             f"seeds ({r0['seed_base']} + i), made by `{doc['command']}` at {doc['commit'][:7]} on {doc['date'][:10]} "
             f"({doc['wall_time_s']:.0f} s, {doc['cores']} cores):", "",
             "| shield | collision rate | 95 % Wilson interval | success % | interventions / episode | by situation "
             "| no safe action |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["collision_ci"]
        by = ", ".join(f"{k}: {v:g}" for k, v in r["interventions_by_situation"].items())
        lines.append(f"| {shield_label(r['shield'])} | {r['collision_rate']:.3f} | [{lo:.3f}, {hi:.3f}] "
                     f"| {r['success_rate']:.1f} | {r['interventions_per_episode']:.2f} | {by} | {r['no_safe_action']} |")
    return "\n".join(lines) + "\n"


def theorem1_markdown(doc: dict) -> str:
    """A Theorem 1 report as a Markdown table with the command beside it."""
    rows = doc["rows"]
    r0 = rows[0]
    episodes = ("at most 20 episodes per state asked for" if r0.get("max_episodes") is None
                else f"at most {r0['max_episodes']} episodes")
    lines = [f"The `{r0['agent']}` agent, {r0['density']} density, γ = {r0['gamma']}, first episode seed {r0['seed']}, "
             f"one state per episode in which the shield intervened ({episodes}), {r0['n_rollouts']} rollouts per "
             f"state and action, made by `{doc['command']}` at {doc['commit'][:7]} on {doc['date'][:10]} "
             f"({doc['cores']} cores):", "",
             "| shield | states where $\\hat Q_c(s, a^{\\odot}) < \\hat Q_c(s, a)$ | 95 % Wilson interval | ties "
             "| immediate cost lower | per situation | wall s |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["ci"]
        per = ", ".join(f"{k}: {v['holds']}/{v['states']}" for k, v in r["by_situation"].items())
        lines.append(f"| {shield_label(r['shield'])} | {r['n_lower']}/{r['n_states']} = "
                     f"{r['fraction']:.2f} | [{lo:.2f}, {hi:.2f}] | {r['n_equal']} | {r['immediate_fraction']:.2f} "
                     f"| {per} | {r['wall_time_s']:.0f} |")
    return "\n".join(lines) + "\n"


def write(what: str, rows: list[dict], json_path: str | Path, command: str, wall_time_s: float) -> dict:
    """Write ``rows`` with their provenance to ``json_path`` and their table beside it (the same name, ``.md``),
    atomically; returns the document written."""
    from mergelab.training.checkpoint import atomic_write_text
    from mergelab.training.logs import provenance

    json_path = Path(json_path)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"command": command, **provenance(1), "wall_time_s": wall_time_s, "rows": rows}
    atomic_write_json(json_path, doc)
    atomic_write_text(json_path.with_suffix(".md"), markdown(what, doc))
    return doc


def markdown(what: str, doc: dict) -> str:
    """The table of a ``collisions`` or ``theorem1`` document."""
    return (collisions_markdown if what == "collisions" else theorem1_markdown)(doc)


def block_name(json_path: str | Path) -> str:
    """The name of the generated block that quotes the table written beside ``json_path``: its parent folder
    and its file name (``compared/collisions-random.md``)."""
    p = Path(json_path)
    return f"{p.parent.name}/{p.stem}.md"
