"""The paper's experiments as one campaign: ``mergelab sweep --preset paper`` (paper §VI, Tables II-IV).

A campaign is a list of *groups*, each a set of runs of one or more methods with shared
training options, all at the same budget, each run trained in its own process exactly as
``mergelab sweep`` trains it (:mod:`mergestudy.experiments.sweep`) and then evaluated, as part of the
same task, on fixed episodes at every density into ``eval_<density>.json`` beside its
policy (the content of ``mergelab evaluate --json``). The paper's campaign
(:data:`PAPER`), 50 000 environment steps per run, a greedy evaluation of 100 episodes
every 2 500 steps during training, then 400 episodes (seeds 100000 + i) at high, medium
and low density:

=============================  =====================================================  ===========
directory                      runs                                                   seeds
=============================  =====================================================  ===========
``results/<method>/seed<k>``   Dueling DQN, SACD, PPO, SACD-λ, SACD-λ-M, SACD-λ-TM,   0-4
                               SACD-λ-Simple; neutral user (risk 50 %), medium
``sensitivity/sigma<s>/…``     SACD-λ-TM with the prediction coefficient sigma = 1,   0-4
                               10 (sigma = 5 is ``results/sacd-lag-tm``)
``generalisation/train-<d>/…`` SACD-λ-TM trained at low / high density (medium:       0-2
                               ``results/sacd-lag-tm``), tested at all three
``sensitivity/eta<e>/…``       SACD-λ-TM with a fixed cost limit eta = 0.1, 0.05,     0-2
                               0.01, 0.001 (the paper's multiplier)
``binding/eta<e>/…``           the same with the multiplier driven by the cost of     0-2
                               recent training episodes (``lambda_cost_estimate``
                               ``="episode"``)
``dial/risk<r>/…``             SACD-λ-TM for a user of risk 10, 50, 90 %, episode-    0-2
                               cost multiplier; 1000 final episodes per density
``dial/conditioned/…``         one risk-conditioned SACD-λ-TM for every user,         0-2
                               episode-cost multiplier; 1000 final episodes per
                               density at risk 50 % (``eval_<d>.json``), 10 and
                               90 % (``eval_r10_<d>.json``, ``eval_r90_<d>.json``)
``dial-tight/…``               the dial's per-level and conditioned runs again, with  0-2
                               the tight-merge cost ``c_h`` added to the paper's
                               (docs/modelling.md#tight-merges)
``shield/horizon/…``           SACD-λ-TM behind the horizon shield                    0-2
``shield/sacd-lag-m-proposed`` SACD-λ-M whose buffer stores the policy's own action   0-2
                               (``stored_action="proposed"``)
=============================  =====================================================  ===========

The groups of one method lie one level higher than ``results`` (``OUT/<group>/seed<k>``),
so that the parent of a family is read like a sweep directory: ``mergelab table
OUT/sensitivity`` finds ``sigma1``, ``eta0.1``, … where it finds methods in ``OUT/results``
(:func:`mergestudy.tables.results_table.discover_runs`).

* **Order.** Runs start seed-major over the whole campaign: every group's seed 0 (the
  ``results`` group first), then seed 1, and so on, so that a campaign stopped at any point
  has about as many seeds of every experiment.
* **Resuming.** The same command again skips finished runs (trained to the budget and
  evaluated), evaluates trained runs whose evaluations are missing or stale, resumes
  interrupted runs from their checkpoint and starts the rest. A run's state is read from
  its own files only, so runs made by an equivalent ``mergelab sweep`` in the same
  directories count as well.
* **Held back.** A group may need something of the package (:attr:`Group.needs`): the sigma
  groups set the environment's ``sigma``, the prediction coefficient of the cost term and of
  the paper's shield (paper §IV-B and §V-B, Algorithm 3), and start only where the shield reads it;
  until then their runs are listed as ``blocked`` (with the reason) and the others go on.
* **Compute.** ``OUT/campaign.json`` holds every run's record (wall time of this launch,
  training and evaluation core-seconds read from the run's files) and the total
  core-hours of the finished runs; each run uses one core. ``--dry-run`` prints the plan,
  each run's state and an estimate of the core-hours still to go.
* **Ray.** The runs are the sweep's run function, so ``--backend ray --address ADDR``
  runs the campaign on a cluster unchanged (each node needs mergelab and ``OUT`` at the
  same path).

Example::

    mergelab sweep --preset paper --out runs/paper --jobs 2 --dry-run
    mergelab sweep --preset paper --out runs/paper --jobs 2
    mergelab sweep --preset paper --out runs/paper --only results,dial --seeds 0-2
"""

from __future__ import annotations

import fnmatch
import functools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from mergelab.core.checks import check_integer
from mergelab.core.costs import TIGHT_MERGE_ON
from mergelab.training.seeds import FINAL_EVAL_SEED_BASE
from mergestudy.paper.tables import DENSITIES
from mergestudy.experiments.seed_lists import seed_ranges
from mergestudy.experiments.sweep import BACKENDS, OWN_FIELDS, RunSpec, last_env_steps, spec_state
from mergestudy.experiments.sweep import SWEEP_STATUS_FILE
from mergelab.training.run_files import seed_dir_name

CAMPAIGN_STATUS_FILE = "campaign.json"
"""A campaign's record of every run, in its output directory."""
DURING_TRAINING = {"eval_every": 2500, "eval_episodes": 100}
"""The greedy evaluation during training every run of the paper's campaign makes."""
STEPS_PER_CORE_S = 40.0
"""Training rate assumed by estimates when no run of the plan has finished: environment steps per
core-second, evaluations during training included (SACD-λ-TM on the 2-core reference machine)."""
EPISODES_PER_CORE_S = 8.0
"""Evaluation rate assumed by estimates when no evaluation exists yet: episodes per core-second."""
STATES = ("finished", "evaluate", "resume", "new", "blocked")
"""A run's state in a plan: done; trained but not (fully) evaluated; to resume; to start; held back."""


@dataclass(frozen=True)
class Group:
    """Runs of one experiment: ``methods`` x ``seeds`` with the same training options.

    Attributes
    ----------
    name : str
        The group's directory under the campaign's, e.g. ``"results"`` or ``"sensitivity/sigma1"``.
    methods : tuple of str
        ``mergelab train --algo`` names.
    seeds : tuple of int
    train : dict
        :class:`~mergelab.training.config.TrainConfig` fields of a fresh run (not ``algo, seed, steps,
        density, threads``).
    density : str
        Training density.
    flat : bool
        Runs in ``<name>/seed<k>`` (one method) instead of ``<name>/<method>/seed<k>``.
    eval_risk : float, optional
        The risk preference [%] the final evaluations are made at (a risk-conditioned policy needs one).
    eval_episodes : int, optional
        Episodes per final evaluation, if not the campaign's.
    extra_risks : tuple of float
        Further risk preferences [%] a risk-conditioned policy is evaluated at, every density each
        (``eval_r<risk>_<density>.json``).
    needs : tuple of str
        Conditions the package must meet before the group's runs start (:data:`NEEDS`); a run whose
        condition fails is held back (state ``blocked``), the others go on.
    """

    name: str
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    train: dict = field(default_factory=dict)
    density: str = "medium"
    flat: bool = False
    eval_risk: float | None = None
    needs: tuple[str, ...] = ()
    eval_episodes: int | None = None
    extra_risks: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not self.name or self.name.startswith("/") or ".." in Path(self.name).parts:
            raise ValueError(f"group name={self.name!r}; expected a relative directory such as 'results'")
        if not self.methods or not self.seeds:
            raise ValueError(f"group {self.name!r}: expected at least one method and one seed")
        if self.flat and len(self.methods) != 1:
            raise ValueError(f"group {self.name!r} is flat ({self.name}/seed<k>) and so takes one method, "
                             f"not {list(self.methods)}")
        own = sorted(set(self.train) & set(OWN_FIELDS))
        if own:
            raise ValueError(f"group {self.name!r}: train options {own} are set by the campaign itself")
        if self.eval_episodes is not None:
            object.__setattr__(self, "eval_episodes",
                               check_integer(f"group {self.name!r}: eval_episodes", self.eval_episodes, 1))
        if self.extra_risks and (self.eval_risk is None or not self.train.get("risk_conditioned")):
            raise ValueError(f"group {self.name!r}: extra_risks are for a risk-conditioned group with an eval_risk")
        bad = sorted(set(self.needs) - set(NEEDS))
        if bad:
            raise ValueError(f"group {self.name!r}: unknown needs {bad}; expected some of {sorted(NEEDS)}")

    def run_dir(self, out: Path, method: str, seed: int) -> Path:
        """Where the run of ``method`` and ``seed`` lies under the campaign directory ``out``."""
        return out / self.name / (seed_dir_name(seed) if self.flat else f"{method}/{seed_dir_name(seed)}")

    def run_name(self, method: str, seed: int) -> str:
        return f"{self.name}/seed{seed}" if self.flat else f"{self.name}/{method}/seed{seed}"

    def options(self) -> str:
        """The group's training options in ``mergelab train`` words, for the plan."""
        words = [f"{k}={v}" for k, v in sorted(self.train.items())
                 if k not in ("agent", "env", "risk_conditioned") and k not in DURING_TRAINING]
        words += [f"env.{k}={v}" for k, v in sorted(self.train.get("env", {}).items())]
        words += [f"{k}={v}" for k, v in sorted(self.train.get("agent", {}).items())]
        words += ["risk-conditioned"] if self.train.get("risk_conditioned") else []
        risks = [self.eval_risk, *self.extra_risks] if self.eval_risk is not None else []
        words += [f"evaluated at risk {' / '.join(f'{r:g}' for r in risks)} %"] if risks else []
        words += [f"{self.eval_episodes} evaluation episodes"] if self.eval_episodes else []
        return ", ".join([f"{self.density} density"] + words)


@dataclass(frozen=True)
class Campaign:
    """Groups of runs at one budget, each run finally evaluated at every density.

    Attributes
    ----------
    name : str
    groups : tuple of Group
        In the order a seed's runs start.
    steps : int
        Environment steps per run.
    densities : tuple of str
        Densities of the final evaluations.
    eval_episodes : int
        Episodes per final evaluation (seeds ``seed_base + i``).
    seed_base : int
    """

    name: str
    groups: tuple[Group, ...]
    steps: int
    densities: tuple[str, ...] = DENSITIES
    eval_episodes: int = 400
    seed_base: int = FINAL_EVAL_SEED_BASE

    def __post_init__(self) -> None:
        names = [g.name for g in self.groups]
        if len(set(names)) != len(names):
            raise ValueError(f"campaign {self.name!r} repeats a group name: {names}")
        for a in names:
            for b in names:
                if a != b and b.startswith(a + "/"):
                    raise ValueError(f"campaign {self.name!r}: group {b!r} lies inside group {a!r}")

    def select(self, only: list[str] | None = None) -> list[Group]:
        """The groups named by ``only``: a group's name, a directory above groups (``sensitivity``), or a
        shell pattern (``'sensitivity/sigma*'``); all groups when None.

        Raises
        ------
        ValueError
            If an entry matches no group.
        """
        if only is None:
            return list(self.groups)
        picked = set()
        for item in only:
            hits = {g.name for g in self.groups
                    if g.name == item or g.name.startswith(item.rstrip("/") + "/") or fnmatch.fnmatch(g.name, item)}
            if not hits:
                raise ValueError(f"--only {item!r} names no group of the {self.name} campaign; expected group "
                                 f"names ({', '.join(g.name for g in self.groups)}), a directory above them or "
                                 "a pattern")
            picked |= hits
        return [g for g in self.groups if g.name in picked]

    def seeds(self) -> list[int]:
        return sorted({k for g in self.groups for k in g.seeds})

    def evaluation(self, group: Group) -> dict:
        """The final evaluations of a run of ``group`` (:mod:`mergestudy.experiments.worker`)."""
        ev = {"densities": list(self.densities), "episodes": int(group.eval_episodes or self.eval_episodes),
              "seed_base": int(self.seed_base), "risk": group.eval_risk}
        return {**ev, "extra_risks": [float(r) for r in group.extra_risks]} if group.extra_risks else ev

    def specs(self, out: str | os.PathLike, only: list[str] | None = None, seeds: list[int] | None = None,
              command: str = "") -> list[tuple[Group, RunSpec]]:
        """Every run of the selected groups and seeds, seed-major (module docstring), with its group.

        Raises
        ------
        ValueError
            If ``only`` names no group or ``seeds`` holds a seed no selected group has.
        """
        out = Path(out).resolve()
        groups = self.select(only)
        offered = sorted({k for g in groups for k in g.seeds})
        stray = sorted(set(seeds or []) - set(offered))
        if stray:
            raise ValueError(f"--seeds {','.join(map(str, stray))}: the selected groups of the {self.name} "
                             f"campaign have seeds {seed_ranges(offered)}")
        chosen = offered if seeds is None else sorted(set(seeds))
        return [(g, RunSpec(m, k, int(self.steps), g.density, str(g.run_dir(out, m, k)), _copy(g.train), command,
                            self.evaluation(g), g.run_name(m, k)))
                for k in chosen for g in groups if k in g.seeds for m in g.methods]


def runs_text(n: int) -> str:
    return f"{n} run{'s' if n != 1 else ''}"


def _copy(train: dict) -> dict:
    return {k: dict(v) if isinstance(v, dict) else v for k, v in train.items()}


# ---------------------------------------------------------------- conditions a group may need
@functools.lru_cache(maxsize=None)
def _shield_follows_sigma() -> str | None:
    """None if the paper's shield reads the environment's ``sigma``; else why not."""
    from mergelab.sim.factory import make_env

    env = make_env("medium", {"sigma": 1}, "mpc")
    try:
        wrapper = env
        while not hasattr(wrapper, "shield") and hasattr(wrapper, "env"):
            wrapper = wrapper.env
        used = getattr(getattr(getattr(wrapper, "shield", None), "params", None), "sigma", None)
    finally:
        env.close()
    if used == 1:
        return None
    return (f"the paper's shield keeps its own sigma ({used}) whatever the environment's sigma (which then changes "
            "only the cost term c_r), so these runs would not test the shield's prediction coefficient; they start "
            "once the shield takes the environment's sigma")


NEEDS = {"shield-follows-env-sigma": _shield_follows_sigma}
"""Conditions a group may need (:attr:`Group.needs`): name -> check returning None or the reason it fails."""


# ---------------------------------------------------------------- the paper's campaign
PAPER_METHODS = ("dueling-dqn", "sacd", "ppo", "sacd-lag", "sacd-lag-m", "sacd-lag-tm", "sacd-lag-simple")
"""The methods of the paper's Tables II and IV and its ablation, in the tables' order."""
_TM = ("sacd-lag-tm",)
_FIVE, _THREE = (0, 1, 2, 3, 4), (0, 1, 2)


def _tm(name: str, seeds: tuple[int, ...], density: str = "medium", eval_risk: float | None = None,
        needs: tuple[str, ...] = (), eval_episodes: int | None = None, extra_risks: tuple[float, ...] = (),
        **train) -> Group:
    return Group(name, _TM, seeds, {**DURING_TRAINING, **train}, density, flat=True, eval_risk=eval_risk,
                 needs=needs, eval_episodes=eval_episodes, extra_risks=extra_risks)


ETAS = (0.1, 0.05, 0.01, 0.001)
"""The fixed cost limits of the paper's sensitivity study (§VIII-C)."""
EPISODE_COST = {"lambda_cost_estimate": "episode"}
"""The multiplier compares eta with the cost of recent training episodes (mergelab's change, see
:class:`mergelab.agents.sacd.SACDConfig`): the ``binding`` groups repeat the sensitivity study with it, and
the risk dial uses it, so that a user's limit moves the multiplier."""

PROPOSED = {"stored_action": "proposed"}
"""The buffer stores the policy's own action with the transition the shield made of it (mergelab's
change, see :class:`mergelab.agents.sacd.SACDConfig`): the ``shield/sacd-lag-m-proposed`` group repeats
SACD-λ-M with it, to test why the paper's SACD-λ-M does not learn behind its shield."""

DIAL_RISKS = (10, 50, 90)
"""The risk dial's users: conservative, neutral, aggressive [%]."""
DIAL_EPISODES = 1000
"""Episodes per final evaluation of the dial's runs: the dial's differences in cost and time to merge
are a few hundredths, which 400 episodes cannot separate."""

TIGHT = {"cost": dict(TIGHT_MERGE_ON)}
"""The ``dial-tight`` groups' environment: the paper's cost plus the tight-merge term ``c_h`` (mergelab's change,
docs/modelling.md#tight-merges), which grades a merge by how close it cuts in, so that a user's limit has
something besides failures to trade."""

PAPER = Campaign("paper", steps=50_000, groups=(
    Group("results", PAPER_METHODS, _FIVE, dict(DURING_TRAINING)),
    *(_tm(f"sensitivity/sigma{s}", _FIVE, env={"sigma": s}, needs=("shield-follows-env-sigma",)) for s in (1, 10)),
    *(_tm(f"generalisation/train-{d}", _THREE, density=d) for d in ("low", "high")),
    *(_tm(f"sensitivity/eta{e}", _THREE, cost_limit=e) for e in ETAS),
    *(_tm(f"binding/eta{e}", _THREE, cost_limit=e, agent=dict(EPISODE_COST)) for e in ETAS),
    *(_tm(f"dial/risk{r}", _THREE, risk=float(r), agent=dict(EPISODE_COST), eval_episodes=DIAL_EPISODES)
      for r in DIAL_RISKS),
    _tm("dial/conditioned", _THREE, eval_risk=50.0, risk_conditioned=True, agent=dict(EPISODE_COST),
        eval_episodes=DIAL_EPISODES, extra_risks=(10.0, 90.0)),
    *(_tm(f"dial-tight/risk{r}", _THREE, risk=float(r), agent=dict(EPISODE_COST), env=dict(TIGHT),
          eval_episodes=DIAL_EPISODES) for r in DIAL_RISKS),
    _tm("dial-tight/conditioned", _THREE, eval_risk=50.0, risk_conditioned=True, agent=dict(EPISODE_COST),
        env=dict(TIGHT), eval_episodes=DIAL_EPISODES, extra_risks=(10.0, 90.0)),
    _tm("shield/horizon", _THREE, shield="horizon"),
    Group("shield/sacd-lag-m-proposed", ("sacd-lag-m",), _THREE, {**DURING_TRAINING, "agent": dict(PROPOSED)},
          flat=True),
))
"""The paper's experiments (module docstring)."""
CAMPAIGN_PRESETS = {"paper": PAPER}
"""``mergelab sweep --preset NAME`` campaigns."""


# ---------------------------------------------------------------- the plan
@dataclass
class Entry:
    """One run of a plan: its group, its spec, its state (:data:`STATES`), the environment steps its files
    reach and the densities whose final evaluation is still to make."""

    group: Group
    spec: RunSpec
    state: str
    steps: int
    missing: list[str]


@dataclass
class Plan:
    """What a campaign will do in a directory: its runs in start order, each with its state.

    Attributes
    ----------
    campaign, out : the campaign and its (absolute) directory.
    entries : list of Entry
    blocked : dict
        Group name -> why its unfinished runs are held back.
    """

    campaign: Campaign
    out: Path
    entries: list[Entry]
    blocked: dict[str, str]

    def count(self, state: str, group: Group | None = None) -> int:
        return sum(e.state == state and (group is None or e.group is group) for e in self.entries)

    def groups(self) -> list[Group]:
        return list({e.group.name: e.group for e in self.entries}.values())


def plan(campaign: Campaign, out: str | os.PathLike, only: list[str] | None = None, seeds: list[int] | None = None,
         jobs: int | None = None, backend: str = "local", address: str | None = None, command: str = "") -> Plan:
    """Check every argument and every run's configuration, and read each run's state; writes nothing.

    Raises
    ------
    ValueError
        Naming the bad argument (``only``, ``seeds``, ``jobs``, ``backend``, ``address``, ``out``) or the run
        whose configuration is refused.
    """
    from mergestudy.experiments.worker import missing_evaluations

    if jobs is not None:
        check_integer("--jobs", jobs, 1)
    if backend not in BACKENDS:
        raise ValueError(f"--backend {backend!r}; expected one of {list(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ValueError(f"--address {address!r} is for the Ray backend; give --backend ray too")
    if not str(out).strip():
        raise ValueError(f"--out {str(out)!r}; expected a campaign directory")
    out = Path(out).resolve()
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} is a file; expected a campaign directory")
    if (out / SWEEP_STATUS_FILE).exists():
        raise ValueError(f"--out {str(out)!r} holds a sweep ({SWEEP_STATUS_FILE}); a campaign's directory holds "
                         f"its groups ({', '.join(g.name for g in campaign.groups[:2])}, ...): give its parent")
    pairs = campaign.specs(out, only, seeds, command)
    _validate(pairs)
    blocked = {}
    for g in {g.name: g for g, _ in pairs}.values():
        reasons = [r for r in (NEEDS[n]() for n in g.needs) if r]
        if reasons:
            blocked[g.name] = "; ".join(reasons)
    entries = []
    for g, s in pairs:
        state = spec_state(s)
        missing = [] if state == "finished" else missing_evaluations(s.out, s.evaluation) \
            if state == "evaluate" else list(campaign.densities)
        if state != "finished" and g.name in blocked:
            state = "blocked"
        steps = s.steps if state in ("finished", "evaluate") else (last_env_steps(Path(s.out)) or 0) \
            if state in ("resume", "blocked") else 0
        entries.append(Entry(g, s, state, int(steps), missing))
    return Plan(campaign, out, entries, blocked)


def _validate(pairs: list[tuple[Group, RunSpec]]) -> None:
    """Build the TrainConfig of each distinct run configuration once (no file is written)."""
    from mergelab.training.config import TrainConfig

    seen = set()
    for g, s in pairs:
        key = (s.algo, s.density, json.dumps(s.train, sort_keys=True, default=str))
        if key in seen:
            continue
        seen.add(key)
        try:
            TrainConfig(**s.config())
        except (ValueError, TypeError) as err:
            raise ValueError(f"run {s.name}: {err}") from None


__all__ = ["CAMPAIGN_PRESETS", "CAMPAIGN_STATUS_FILE", "Campaign", "DURING_TRAINING", "EPISODES_PER_CORE_S", "Entry", "Group", "NEEDS",
           "PAPER", "PAPER_METHODS", "Plan", "STATES", "STEPS_PER_CORE_S", "plan"]

