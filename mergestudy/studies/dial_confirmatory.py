"""The preregistered test of the per-level risk dial (``data/dial-time/preregistration.md``), analysed as
written there before the runs were made.

Per-level SACD-λ-TM policies for risk 10 % and 90 %, trained with the same seeds (5-9) and evaluated on
the same 1000 fresh medium scenes. For each training seed s:

* ``d_s = T90(s) - T10(s)``, ``T`` a run's mean time to merge over its successful episodes (H1: below 0);
* ``e_s = C90(s) - C10(s)``, ``C`` a run's mean episode cost as it was trained to count it, the paper's
  cost plus the tight-merge term ``c_h`` (H2: above 0).

Each hypothesis gets a one-sided paired t test on its five differences; Holm's correction over the two at
alpha = 0.05 decides which are confirmed. Intervals are the Student t interval over the seed differences.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mergelab.training.checkpoint import atomic_write_json, atomic_write_text
from mergelab.core.intervals import seed_interval
from mergestudy.stats import holm, paired_test
from mergestudy.studies.dial_records import episode_arrays, read_group

LEVELS = (10, 90)
"""The two risk levels compared (per-level policies)."""
EVAL_FILE = "eval_medium.json"
PREREGISTERED_ALPHA = 0.05
"""Family-wise error rate over the two hypotheses (Holm)."""
SMALLEST_EFFECT = {"time_to_merge": 0.1, "cost": 0.005}
"""The smallest effects of interest the preregistration names: seconds of time to merge, episode cost."""
HYPOTHESES = (
    ("H1", "time_to_merge", "less", "time to merge (s) at risk 90 % minus risk 10 %, claimed below 0"),
    ("H2", "cost", "greater", "episode cost as trained at risk 90 % minus risk 10 %, claimed above 0"),
)
OUTCOMES = {
    (True, True): "on this road, with a price on time, the per-level dial trades cost for time in the direction "
                  "the paper claims; the size of the time effect is read against 0.1 s",
    (False, True): "the dial moves cost, not time: the exploratory reading stands, and the paired within-seed "
                   "agreement of the pilot was not enough to show a time effect on new seeds",
    (True, False): "the price on time moves the aggressive user sooner without a cost difference that five seeds "
                   "can show",
    (False, False): "five new seeds show neither side of the dial under these settings",
}
"""What each outcome means, ``(H1 confirmed, H2 confirmed) -> reading``, as the preregistration wrote it
before the runs."""


@dataclass(frozen=True)
class RunSummary:
    """One run's per-seed numbers (successful episodes for time to merge; cost as trained)."""

    risk: int
    seed: int
    episodes: int
    success_rate: float
    collision_rate: float
    cost: float
    paper_cost: float
    time_to_merge: float


def summarise(rows: list[dict], risk: int, seed: int) -> RunSummary:
    a = episode_arrays(rows)
    paper = [float(r.get("paper_cost", r["cost"])) for r in rows]
    crashed = [bool(r.get("crashed")) for r in rows]
    return RunSummary(risk, seed, len(rows), 100.0 * float(np.mean(a["success"])), float(np.mean(crashed)),
                      float(np.mean(a["cost"])), float(np.mean(paper)), float(np.nanmean(a["time_to_merge"])))


def analyse(root: str | Path) -> dict:
    """The preregistered analysis of the runs under ``root`` (``risk10/seed<s>/``, ``risk90/seed<s>/``)."""
    root = Path(root)
    runs = {risk: {s: summarise(rows, risk, s) for s, rows in read_group(root / f"risk{risk}", EVAL_FILE).items()}
            for risk in LEVELS}
    seeds = sorted(set(runs[LEVELS[0]]) & set(runs[LEVELS[1]]))
    missing = sorted((set(runs[LEVELS[0]]) | set(runs[LEVELS[1]])) - set(seeds))
    if len(seeds) < 2:
        raise ValueError(f"{root}: {len(seeds)} seed(s) with both risk levels evaluated; the test needs at least 2")
    tests = []
    for name, metric, alternative, text in HYPOTHESES:
        lo = [getattr(runs[LEVELS[0]][s], metric) for s in seeds]
        hi = [getattr(runs[LEVELS[1]][s], metric) for s in seeds]
        t = paired_test(hi, lo, alternative=alternative)
        tests.append({"hypothesis": name, "metric": metric, "alternative": alternative, "claim": text,
                      "smallest_effect": SMALLEST_EFFECT[metric], "differences": list(t.differences),
                      "mean": t.mean, "interval": [t.lo, t.hi], "bound": t.bound, "statistic": t.statistic,
                      "df": t.df, "p": t.p})
    adjusted, rejected = holm([t["p"] for t in tests], PREREGISTERED_ALPHA)
    for t, p_holm, reject in zip(tests, adjusted, rejected):
        t["p_holm"], t["confirmed"] = p_holm, bool(reject)
        t["reading"] = reading(t)
    levels = [level_summary(r, [runs[r][s] for s in seeds]) for r in LEVELS]
    return {"seeds": seeds, "seeds_missing_a_level": missing, "alpha": PREREGISTERED_ALPHA, "levels": list(LEVELS),
            "runs": [asdict(runs[r][s]) for r in LEVELS for s in sorted(runs[r])], "per_level": levels,
            "tests": tests}


DESCRIPTIVE = (("success_rate", "success %", (0.0, 100.0)), ("collision_rate", "collision rate", (0.0, 1.0)),
               ("paper_cost", "paper's cost", (0.0, None)), ("cost", "cost as trained", (0.0, None)),
               ("time_to_merge", "time to merge s", (0.0, None)))
"""The per-level numbers reported beside the test, descriptively: (field, label, bounds of the value)."""


def level_summary(risk: int, runs: list[RunSummary]) -> dict:
    """One risk level over the paired seeds: each descriptive number's mean over seeds and its Student t
    interval over seeds (the project's seed-level interval), clipped to where the number lies."""
    out = {"risk": risk, "seeds": [r.seed for r in runs]}
    for field, _, bounds in DESCRIPTIVE:
        values = [getattr(r, field) for r in runs]
        out[field] = {"mean": float(np.mean(values)), "interval": list(seed_interval(values, bounds=bounds))}
    return out


def reading(t: dict) -> str:
    """What one test's outcome means, in the preregistration's terms."""
    lo, hi = t["interval"]
    small = t["smallest_effect"]
    if not t["confirmed"]:
        return "not confirmed: the five seeds do not show the claimed direction after Holm's correction"
    if -small < lo and hi < small:
        return f"confirmed, and smaller than the smallest effect of interest ({small}): the interval lies inside ±{small}"
    return "confirmed"


def _fmt(x: float, metric: str) -> str:
    return f"{x:.3f}" if metric == "time_to_merge" else f"{x:.4f}"


def _p(p: float) -> str:
    return f"{p:.4f}" if p >= 1e-4 else f"{p:.1e}"


def _fmt_field(field: str) -> str:
    return {"success_rate": ".1f", "collision_rate": ".3f", "time_to_merge": ".3f"}.get(field, ".4f")


def report(result: dict) -> str:
    """The result as Markdown."""
    lines = ["### The preregistered test of the per-level risk dial (confirmatory)", "",
             "Analysed as `data/dial-time/preregistration.md` fixed before the runs: per-level SACD-λ-TM at risk "
             f"10 % and 90 %, training seeds {', '.join(map(str, result['seeds']))}, the same 1000 fresh medium "
             "scenes (seeds 105000 + i) for every run; differences paired by training seed, one-sided paired t "
             f"tests, Holm's correction over the two hypotheses at α = {result['alpha']}, Student t intervals "
             "over the seed differences.", "",
             "| risk % | seed | success % | collision rate | cost as trained | paper's cost | time to merge s |",
             "|---|---|---|---|---|---|---|"]
    for r in result["runs"]:
        lines.append(f"| {r['risk']} | {r['seed']} | {r['success_rate']:.1f} | {r['collision_rate']:.3f} | "
                     f"{r['cost']:.4f} | {r['paper_cost']:.4f} | {r['time_to_merge']:.3f} |")
    lines += ["", "Each level over the paired seeds (mean [95 % t interval over seeds]):", "",
              "| risk % | " + " | ".join(label for _, label, _ in DESCRIPTIVE) + " |",
              "|---" * (len(DESCRIPTIVE) + 1) + "|"]
    for lv in result["per_level"]:
        cells = []
        for field, _, _ in DESCRIPTIVE:
            m, (lo, hi) = lv[field]["mean"], lv[field]["interval"]
            f = _fmt_field(field)
            cells.append(f"{m:{f}} [{lo:{f}}, {hi:{f}}]")
        lines.append(f"| {lv['risk']} | " + " | ".join(cells) + " |")
    lines += ["", "| hypothesis | difference (risk 90 − risk 10) | per seed | mean [95 %] | one-sided 95 % bound "
              "| p | p (Holm) | outcome |", "|---|---|---|---|---|---|---|---|"]
    for t in result["tests"]:
        m = t["metric"]
        per_seed = " / ".join(_fmt(d, m) for d in t["differences"])
        bound = (f"< {_fmt(t['bound'], m)}" if t["alternative"] == "less" else f"> {_fmt(t['bound'], m)}")
        lines.append(f"| {t['hypothesis']}: {t['claim']} | {m.replace('_', ' ')} | {per_seed} | "
                     f"{_fmt(t['mean'], m)} [{_fmt(t['interval'][0], m)}, {_fmt(t['interval'][1], m)}] | {bound} | "
                     f"{_p(t['p'])} | {_p(t['p_holm'])} | **{t['reading']}** |")
    if result["seeds_missing_a_level"]:
        lines += ["", f"Seeds left out (one level not evaluated): {result['seeds_missing_a_level']}."]
    return "\n".join(lines) + "\n"


def outcome(result: dict) -> str:
    """The preregistered meaning of the result's pair of outcomes (:data:`OUTCOMES`)."""
    confirmed = {t["hypothesis"]: bool(t["confirmed"]) for t in result["tests"]}
    return OUTCOMES[(confirmed["H1"], confirmed["H2"])]


def summary(result: dict) -> str:
    """The result in a few lines, for a document that links to the whole report: each hypothesis's outcome,
    its mean seed difference with the t interval, its p before and after Holm, and the preregistered
    meaning of the outcome."""
    n = len(result["seeds"])
    lines = [f"Preregistered before the runs, analysed once: per-level SACD-λ-TM at risk 90 % minus risk 10 %, "
             f"paired by training seed ({n} new seeds, 1000 fresh medium scenes each), one-sided paired t tests, "
             f"Holm over the two at α = {result['alpha']}.", ""]
    units = {"time_to_merge": " s", "cost": ""}
    for t in result["tests"]:
        m = t["metric"]
        word = "confirmed" if t["confirmed"] else "not confirmed"
        lines.append(f"- **{t['hypothesis']}** ({t['claim']}): **{word}**; mean difference "
                     f"{_fmt(t['mean'], m)}{units[m]} [{_fmt(t['interval'][0], m)}, {_fmt(t['interval'][1], m)}], "
                     f"p = {_p(t['p'])}, after Holm {_p(t['p_holm'])}.")
    lines += ["", f"Reading, as preregistered: {outcome(result)}."]
    return "\n".join(lines) + "\n"


RESULT_BLOCKS = ("confirmatory/result.md", "confirmatory/summary.md")
"""The blocks a ``--readme`` file may hold: the whole report, and its summary."""


def write(root: str | Path) -> dict[str, Path]:
    """Analyse ``root`` and write ``result.md``, ``summary.md`` and ``result.json`` beside its runs
    (atomically); returns ``{"md", "summary", "json"} -> path``."""
    root = Path(root)
    result = analyse(root)
    paths = {"md": root / "result.md", "summary": root / "summary.md", "json": root / "result.json"}
    atomic_write_json(paths["json"], result)
    atomic_write_text(paths["md"], report(result))
    atomic_write_text(paths["summary"], summary(result))
    return paths


__all__ = ["PREREGISTERED_ALPHA", "DESCRIPTIVE", "EVAL_FILE", "HYPOTHESES", "LEVELS", "OUTCOMES", "RESULT_BLOCKS", "RunSummary", "SMALLEST_EFFECT", "analyse",
           "level_summary", "outcome", "reading", "report", "summarise", "summary", "write"]
