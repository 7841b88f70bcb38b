"""Exercise checks of lesson 07 (baselines and ablations), on the framework of :mod:`checking`.

Each check prints one ``✓`` line, or one ``✗`` line per failing case with the hint of the known
mistake its result matches, and never raises. The cases, references and known mistakes live here, so
that no answer or reference value stands in the notebook.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from checking import Case, Failures, Mistake, _outside_shortcut, answered, check, check_function, named_answers

__all__ = ["check_isolates", "check_dqn_target", "check_seed_family", "check_paper_sweep"]


# --- 07-1: what each ablation isolates -------------------------------------------------------------

PARTNERS = {"sacd": "sacd-lag", "sacd-lag": "sacd-lag-m", "sacd-lag-m": "sacd-lag-tm", "sacd-lag-simple": "sacd-lag-tm"}
"""Each ablation and the method the paper compares it with."""
PARTS = ("constraint", "shield", "n-step", "mpc-prediction")

_PART_HINTS = {
    "constraint": "one of the two is constrained (J_C ≤ η) and the other is not",
    "shield": "one of the two runs behind a shield and the other without any",
    "n-step": "the two bootstrap over different numbers of steps n",
    "mpc-prediction": "both are shielded; their shields predict the ego's motion differently",
}


def _differs(p, q) -> list[str]:
    """The parts in which methods ``p`` and ``q`` differ, read from their switches and shields."""
    out = {"constraint": p.constrained != q.constrained, "shield": (p.shield is None) != (q.shield is None),
           "n-step": p.switches.get("n_step") != q.switches.get("n_step"),
           "mpc-prediction": None not in (p.shield, q.shield) and p.shield != q.shield}
    return [k for k, v in out.items() if v]


@named_answers
def check_isolates(label: str, removes) -> None:
    """Exercise 07-1: ``removes = {ablation: part}``, judged by the methods' own switches."""
    from mergelab.training.methods import get_method

    def test():
        answered(removes)
        if not isinstance(removes, dict) or set(removes) != set(PARTNERS):
            raise AssertionError(f"give a dict with one answer for each of {sorted(PARTNERS)}")
        lines = []
        for name, part in removes.items():
            if part not in PARTS:
                lines.append(f"{name}: {part!r} is not one of {', '.join(PARTS)}")
                continue
            truth = _differs(get_method(name), get_method(PARTNERS[name]))
            if truth != [part]:
                lines.append(f"{name} against {PARTNERS[name]}: not {part!r}; {_PART_HINTS[truth[0]]}: "
                             f"compare their switches")
        if lines:
            raise Failures(lines)
        return "each ablation differs from the method it is compared with in exactly that part"

    check(label, test)


# --- 07-2: the Dueling double-DQN target --------------------------------------------------------------

def _heads(net, obs, *, aggregate="mean"):
    """``Q`` of a Dueling network from its trunk and two heads, with switches for the known mistakes."""
    import torch

    with torch.no_grad():
        h = torch.relu(net.trunk(obs))
        v, a = net.value(h), net.advantage(h)
        if aggregate == "mean":
            return v + a - a.mean(dim=-1, keepdim=True)
        if aggregate == "max":
            return v + a - a.max(dim=-1, keepdim=True).values
        return v + a  # "none": nothing subtracted


def _target(online, target, batch, *, aggregate="mean", select="online", done=True, cost=True, discount="batch"):
    """The double-DQN target ``(R − C) + discount (1 − done) Q_targ(s', argmax_a Q(s', a))``, with switches."""
    import torch

    with torch.no_grad():
        q_sel = _heads(online if select == "online" else target, batch.next_obs, aggregate=aggregate)
        q_val = _heads(online if select == "both-online" else target, batch.next_obs, aggregate=aggregate)
        if select == "both-online":
            q_sel = q_val
        a_star = q_sel.argmax(dim=-1, keepdim=True)
        v_next = q_val.gather(1, a_star).squeeze(1)
        disc = batch.discounts if discount == "batch" else torch.full_like(batch.discounts, 0.99)
        live = (1.0 - batch.dones) if done else torch.ones_like(batch.dones)
        return ((batch.rewards - (batch.costs if cost else 0.0)) + disc * live * v_next).numpy()


def _dqn_cases():
    """Random Dueling networks (online, and a target that lags it) and n-step batches."""
    import torch

    from mergelab.agents.dqn import DQNConfig, DuelingDQN
    from mergelab.agents.replay import Batch

    specs = [("8 transitions, 5 actions, one-step targets, 2 of them terminal", 8, 6, 5, (32, 32), 1, 2),
             ("16 transitions, 5 actions, three-step targets (discount γ³), 4 terminal", 16, 10, 5, (64, 64), 3, 4),
             ("12 transitions, 3 actions, one hidden layer", 12, 4, 3, (16,), 1, 3),
             ("6 transitions, 5 actions, every one terminal", 6, 6, 5, (32, 32), 1, 6),
             ("10 transitions, 5 actions, none terminal, large advantages", 10, 8, 5, (32, 32), 2, 0),
             ("1 transition, 4 actions", 1, 5, 4, (8, 8), 1, 0)]
    cases = []
    for k, (name, b, obs_dim, n_actions, hidden, n, terminal) in enumerate(specs):
        g = torch.Generator().manual_seed(700 + k)
        agent = DuelingDQN(obs_dim, n_actions, DQNConfig(hidden_sizes=hidden, n_step=n), seed=k)
        with torch.no_grad():  # the target network lags the online one: they disagree on the best action
            for p in agent.q_target.parameters():
                p.add_(0.5 * torch.randn(p.shape, generator=g))
            if "large advantages" in name:
                for net in (agent.q, agent.q_target):
                    net.advantage.weight.mul_(8.0)
                    net.advantage.bias.add_(torch.randn(n_actions, generator=g))
        for p in list(agent.q.parameters()) + list(agent.q_target.parameters()):
            p.requires_grad_(False)
        dones = torch.zeros(b)
        dones[torch.randperm(b, generator=g)[:terminal]] = 1.0
        batch = Batch(obs=torch.randn(b, obs_dim, generator=g), actions=torch.randint(0, n_actions, (b,), generator=g),
                      rewards=(torch.rand(b, generator=g) * 2 - 0.5) * n,
                      costs=torch.rand(b, generator=g) * torch.tensor([0.0, 0.2, 0.5])[torch.randint(0, 3, (b,), generator=g)],
                      next_obs=2 * torch.randn(b, obs_dim, generator=g), discounts=torch.full((b,), 0.99 ** n),
                      dones=dones, etas=torch.zeros(b))
        cases.append(Case(name, (agent.q, agent.q_target, batch), extra=agent))
    return cases


@named_answers
def check_dqn_target(label: str, fn) -> None:
    """Exercise 07-2: ``fn(online, target, batch) -> y``, against ``mergelab.agents.dqn.DuelingDQN.targets``."""
    from mergelab.agents import dqn

    cases = _dqn_cases()
    want = {id(c.args[2]): c.extra.targets(c.args[2]).numpy() for c in cases}

    def reference(online, target, batch):
        return want[id(batch)]

    def as_array(got):
        try:
            import torch

            return got.detach().cpu().numpy() if isinstance(got, torch.Tensor) else got
        except Exception:  # noqa: BLE001
            return got

    def learner(online, target, batch):
        return as_array(fn(online, target, batch))

    t = _target
    mistakes = [
        Mistake("Q = V + A − mean_a A: subtract the mean of the advantages over the actions, not their maximum",
                variant=lambda o, g, b: t(o, g, b, aggregate="max")),
        Mistake("Q = V + A − mean_a A: subtract the mean advantage; V + A alone is not what the network learned",
                variant=lambda o, g, b: t(o, g, b, aggregate="none")),
        Mistake("double DQN: the online network picks a* = argmax_a Q(s', a), the target network values it; "
                "you let the target network do both (plain DQN's max)",
                variant=lambda o, g, b: t(o, g, b, select="target")),
        Mistake("double DQN: the online network picks a*, but the target network values it; you used the online "
                "network for both", variant=lambda o, g, b: t(o, g, b, select="both-online")),
        Mistake("a terminated window has no next state to bootstrap from: multiply the bootstrap by (1 − done)",
                variant=lambda o, g, b: t(o, g, b, done=False)),
        Mistake("Dueling DQN learns from reward − cost: subtract the batch's costs",
                variant=lambda o, g, b: t(o, g, b, cost=False)),
        Mistake("bootstrap with the batch's own discounts (γⁿ for an n-step window), not a fixed γ",
                variant=lambda o, g, b: t(o, g, b, discount="fixed")),
    ]
    if not callable(fn):
        check_function(label, fn, [])
        return
    learner.__wrapped__ = fn
    check_function(label, learner, cases, reference, mistakes=mistakes, atol=1e-5, rtol=1e-5,
                   replaces=[(dqn.DuelingQNetwork, "forward"), (dqn.DuelingQNetwork, "greedy"),
                             (dqn.DuelingDQN, "targets")],
                   hint="y = (R − C) + discount (1 − done) Q_targ(s', argmax_a Q_online(s', a)), each Q = V + A − mean A",
                   note=f"your targets agree with mergelab's Dueling DQN on all {len(cases)} batches")


# --- 07-3: a family of seed-level comparisons -------------------------------------------------------

def _seed_means(episodes) -> np.ndarray:
    return np.array([np.mean(np.asarray(e, dtype=float)) for e in episodes])


def _welch_p(a, b, *, equal_var=False, sided="greater"):
    from scipy import stats

    a, b = np.asarray(a, float), np.asarray(b, float)
    res = stats.ttest_ind(a, b, equal_var=equal_var, alternative="two-sided" if sided == "two" else sided)
    return float(res.pvalue)


def _holm(p, *, kind="holm"):
    p = np.asarray(p, dtype=float)
    m = len(p)
    if kind == "bonferroni":
        return np.minimum(1.0, m * p)
    order = np.argsort(p, kind="stable")
    out, running = np.empty(m), 0.0
    for rank, i in enumerate(order):
        step = min(1.0, (m - rank) * p[i])
        running = max(running, step) if kind == "holm" else step
        out[i] = running
    return out


def _family(family, *, pooled=False, equal_var=False, sided="greater", kind="holm"):
    """``{claim: (p, adjusted p)}`` of "a higher than b" per claim, with switches for the known mistakes."""
    names = list(family)
    ps = []
    for name in names:
        ea, eb = family[name]
        if pooled:
            a, b = np.concatenate([np.asarray(e, float) for e in ea]), np.concatenate([np.asarray(e, float) for e in eb])
        else:
            a, b = _seed_means(ea), _seed_means(eb)
        ps.append(_welch_p(a, b, equal_var=equal_var, sided=sided))
    adj = _holm(ps, kind=kind)
    return {name: (ps[k], float(adj[k])) for k, name in enumerate(names)}


def _seeds(rng, n, m, mean, between, kind="success"):
    """``n`` seeds of ``m`` episodes: success 0/1 (rates spread by ``between``) or per-episode costs."""
    out = []
    for _ in range(n):
        level = float(np.clip(mean + rng.normal(0, between), 0.01, 0.99))
        if kind == "success":
            out.append((rng.random(m) < level).astype(float))
        else:
            out.append(np.round(rng.exponential(level, m), 3))
    return out


def _families():
    rng = np.random.default_rng(707)
    s = lambda *a, **k: _seeds(rng, *a, **k)  # noqa: E731
    return [
        ("three claims on success, five seeds a side, 200 episodes each",
         {"TM over M": (s(5, 200, 0.95, 0.01), s(5, 200, 0.80, 0.15)),
          "TM over lambda": (s(5, 200, 0.95, 0.01), s(5, 200, 0.93, 0.02)),
          "lambda over SACD": (s(5, 200, 0.93, 0.02), s(5, 200, 0.90, 0.03))}),
        ("four claims, three seeds against five, 100 episodes each",
         {"a": (s(3, 100, 0.9, 0.02), s(5, 100, 0.7, 0.1)), "b": (s(3, 100, 0.9, 0.02), s(5, 100, 0.86, 0.03)),
          "c": (s(3, 100, 0.85, 0.05), s(5, 100, 0.84, 0.05)), "d": (s(3, 100, 0.95, 0.01), s(5, 100, 0.6, 0.2))}),
        ("two claims on mean cost, four seeds a side, seeds of unequal length",
         {"cost x": ([np.round(rng.exponential(0.1, m), 3) for m in (50, 400, 120, 80)], s(4, 150, 0.05, 0.01, "cost")),
          "cost y": (s(4, 150, 0.2, 0.05, "cost"), s(4, 90, 0.06, 0.02, "cost"))}),
        ("five claims, four seeds a side, 300 episodes each",
         {f"claim {k}": (s(4, 300, 0.92, 0.02), s(4, 300, 0.92 - d, 0.03)) for k, d in
          enumerate((0.06, 0.03, 0.0, 0.04, 0.015))}),
        ("one claim, the first side lower", {"only": (s(5, 200, 0.8, 0.05), s(5, 200, 0.9, 0.02))}),
    ]


@named_answers
def check_seed_family(label: str, fn) -> None:
    """Exercise 07-3: ``fn(family) -> {claim: (p, p_holm)}``, against ``mergestudy.stats`` (Welch and Holm)."""
    from mergestudy import stats

    if _outside_shortcut(label, fn, "scipy", ("ttest_ind", "ttest_ind_from_stats", "multipletests"),
                         "compute Welch's t, its degrees of freedom and Holm's steps yourself "
                         "(scipy.stats.t.sf is fine)"):
        return
    cases = [Case(name, (fam,)) for name, fam in _families()]

    def reference(family):
        ps = [stats.welch_test(_seed_means(a), _seed_means(b), "greater").p for a, b in family.values()]
        adj, _ = stats.holm(ps)
        return {name: (ps[k], adj[k]) for k, name in enumerate(family)}

    f = _family
    mistakes = [
        Mistake("the unit of replication is the training seed: average each seed's episodes first, then test the "
                "seed means; pooling the episodes treats every episode as a separate run",
                variant=lambda fam: f(fam, pooled=True)),
        Mistake("the claim has a direction (a higher than b): give the one-sided p, P(T ≥ t), not the two-sided one",
                variant=lambda fam: f(fam, sided="two")),
        Mistake("'a higher than b' is the upper tail, P(T ≥ t); you gave the lower one",
                variant=lambda fam: f(fam, sided="less")),
        Mistake("that is Student's t with a pooled variance: Welch's test keeps each side's variance, "
                "se² = s_a²/n_a + s_b²/n_b, with the Welch–Satterthwaite degrees of freedom",
                variant=lambda fam: f(fam, equal_var=True)),
        Mistake("that is Bonferroni's m·p for every claim: Holm multiplies the smallest p by m, the next by m − 1, ...",
                variant=lambda fam: f(fam, kind="bonferroni")),
        Mistake("Holm's adjusted p never falls as p grows: take the running maximum of (m − i + 1) p_(i) over the "
                "sorted p-values", variant=lambda fam: f(fam, kind="stepwise")),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-9, rtol=1e-7,
                   replaces=[(stats, "welch_test"), (stats, "holm"), (stats, "paired_test")],
                   hint="per claim: Welch's one-sided p on the seed means; then Holm's step-down over the family",
                   note=f"your p-values and Holm's adjusted ones agree with mergestudy's on all {len(cases)} families")


# --- 07-4: the paper's sweep as a command ---------------------------------------------------------------

PAPER_SWEEP = {"seeds": list(range(5)), "steps": 500_000, "density": "medium", "jobs": 4, "out": "runs/paper"}
"""What exercise 07-4 asks for, besides the methods (read from the paper's tables)."""


@named_answers
def check_paper_sweep(label: str, args) -> None:
    """Exercise 07-4: the argument list of ``mergelab sweep`` for the paper's comparison and ablation."""
    from mergelab.ui.cli import build_parser
    from mergestudy.experiments import sweep as S
    from mergestudy.paper import tables as paper

    def test():
        answered(args)
        if not isinstance(args, (list, tuple)) or not all(isinstance(a, str) for a in args):
            raise AssertionError("give a list of strings, e.g. [\"sweep\", \"--algos\", ...]")
        try:
            parsed = build_parser().parse_args(list(args))
        except SystemExit:
            raise AssertionError("mergelab does not accept these arguments (its message is above)") from None
        if parsed.command != "sweep":
            raise AssertionError(f"the subcommand is {parsed.command!r}, not 'sweep'")
        cfg = S.SweepConfig(algos=parsed.algos, seeds=parsed.seeds, steps=parsed.steps, out=parsed.out,
                            density=parsed.density, jobs=parsed.jobs)
        want = set(paper.paper_methods()) - {"lattice"} | {"sacd-lag-simple"}
        lines = []
        missing, extra = want - set(cfg.algos), set(cfg.algos) - want
        if "sacd-lag-simple" in missing:
            lines.append("SACD-λ-Simple is missing: it is in no table, but the paper trains it for its "
                         "motion-prediction figure")
        elif missing or extra:
            lines.append(f"the methods: missing {sorted(missing)}, not trained by the paper {sorted(extra)}; "
                         f"Lattice does not learn, so it is evaluated, not trained")
        if cfg.seeds != PAPER_SWEEP["seeds"]:
            lines.append(f"seeds {cfg.seeds}: --seeds takes a list (1,3) or a range (2-6); a single number is "
                         f"one seed")
        if cfg.steps != PAPER_SWEEP["steps"] or cfg.density != PAPER_SWEEP["density"]:
            lines.append(f"steps {cfg.steps}, density {cfg.density}: the paper trains 0.5 M steps at its medium "
                         f"density")
        if cfg.jobs != PAPER_SWEEP["jobs"] or Path(parsed.out) != Path(PAPER_SWEEP["out"]):
            lines.append(f"jobs {cfg.jobs}, out {parsed.out}: read the exercise again")
        if lines:
            raise Failures(lines)
        return f"{len(cfg.runs())} runs (methods × seeds), each its own process"

    check(label, test)
