"""Achieved cost against a fixed cost limit eta (paper §VIII-C), for both multipliers.

The paper trains SACD-λ-TM with a fixed cost limit eta = 0.1, 0.05, 0.01, 0.001 and reports that "the average
cost is highly sensitive to the value of η". The campaign (:mod:`mergestudy.experiments.campaign`) runs the study twice:
``sensitivity/eta<e>/seed<k>/`` with the paper's multiplier (λ follows the cost critic's estimate) and
``binding/eta<e>/seed<k>/`` with mergelab's episode-cost multiplier (λ follows the cost of recent training
episodes), each evaluated on 400 episodes per density. :func:`eta_table` gives per eta the mean evaluation
cost, success and time to merge as means over seeds with their t intervals over seeds (the cells of
:mod:`mergestudy.studies.dial_cells`, which compute a cell from the same per-seed values as the results
table, so that a cell of this report and the same cell of ``claims.md`` agree), the final training
multiplier λ (the last ``lambda`` of ``log.csv``) and the ratio cost / eta, which says whether the limit
binds at evaluation (about 1) or is left far above the cost (well below 1); :func:`eta_goals` asks whether
the cost rises with eta, with Welch's test of the two ends and its power for a smallest effect of interest
(:data:`mergestudy.stats.SMALLEST_EFFECTS`); :func:`write_eta_report` writes ``eta.md`` and ``eta.json``.
Nothing is evaluated here.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np

from mergestudy.studies import risk_dial as D
from mergelab.training.checkpoint import read_json
from mergestudy.tables.curves import read_log
from mergestudy.stats import (BOOTSTRAP_RESAMPLES, SMALLEST_EFFECTS, check_confidence, power_statement, separated,
                              welch_test)
from mergestudy.experiments.campaign import ETAS

ETA_VARIANTS = {"sensitivity": "the paper's multiplier (λ driven by the cost critic's estimate)",
                "binding": "mergelab's episode-cost multiplier (λ driven by the cost of recent training episodes)"}
"""The two eta studies: folder of the data root and what drives their multiplier."""


def _eta_groups(base: Path) -> list[tuple[float, str, Path]]:
    out = []
    for d in base.iterdir() if base.is_dir() else ():
        m = re.fullmatch(r"eta([0-9.eE+-]+)", d.name)
        if m and d.is_dir():
            try:
                out.append((float(m.group(1)), d.name, d))
            except ValueError:
                continue
    return sorted(out)


def _final_lambda(run_dir: Path) -> float | None:
    """The last finite ``lambda`` of ``run_dir/log.csv``, or None."""
    log = read_log(run_dir / "log.csv") if (run_dir / "log.csv").is_file() else {}
    lam = np.asarray(log.get("lambda", []), dtype=float)
    lam = lam[np.isfinite(lam)]
    return float(lam[-1]) if lam.size else None


def eta_table(root: str | os.PathLike, density: str = "medium", confidence: float = 0.95,
              resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> dict:
    """Achieved evaluation cost against the fixed cost limit eta, for both multipliers (paper §VIII-C).

    Parameters
    ----------
    root : path
        A data root holding ``sensitivity/eta<e>/seed<k>/`` and ``binding/eta<e>/seed<k>/``.
    density, confidence, resamples, seed
        As :func:`mergestudy.studies.risk_dial.dial_table`.

    Returns
    -------
    dict
        ``{"root", "density", "confidence", "etas", "variants": [{"variant", "words", "rows", "missing"}],
        "missing"}``; a row holds ``eta`` (from the folder name), ``group``, ``seeds``, ``episodes``,
        ``cost_limit`` (the distinct ``train.cost_limit`` of the runs' ``config.json``), ``cost`` and
        ``time_to_merge`` (means over seeds with their t intervals, as :func:`dial_table`), ``success``,
        ``final_lambda`` (``mean`` over seeds of the last ``lambda`` of ``log.csv``, ``per_seed``) and
        ``ratio`` (cost / eta: ``mean``, ``lo``, ``hi``). ``missing`` names the groups of :data:`ETAS`
        without an evaluation.
    """
    root, density = Path(root), D.check_density(density)
    confidence, resamples = check_confidence(confidence), D.check_resamples(resamples)
    variants, missing = [], []
    for variant, words in ETA_VARIANTS.items():
        rows = []
        for eta, name, group in _eta_groups(root / variant):
            found = D.read_group(group, f"eval_{density}.json")
            if not found:
                continue
            arrays = [D.episode_arrays(r) for r in found.values()]
            cost = D.mean_cell(arrays, "cost", confidence, resamples, seed)
            lams = {k: _final_lambda(group / f"seed{k}") for k in found}
            limits = sorted({(read_json(group / f"seed{k}" / "config.json") or {}).get("train", {}).get("cost_limit")
                             for k in found} - {None})
            lam = [v for v in lams.values() if v is not None]
            rows.append({"eta": eta, "group": f"{variant}/{name}", "seeds": sorted(found),
                         "episodes": [len(r) for r in found.values()], "cost_limit": limits, "cost": cost,
                         "success": D.rate_cell(arrays, confidence),
                         "time_to_merge": D.mean_cell(arrays, "time_to_merge", confidence, resamples, seed),
                         "final_lambda": {"mean": float(np.mean(lam)) if lam else None,
                                          "per_seed": list(lams.values())},
                         "ratio": {k: (None if cost[k] is None else cost[k] / eta) for k in ("mean", "lo", "hi")}})
        have = [r["eta"] for r in rows]
        lost = [f"{variant}/eta{e:g}/seed<k>/eval_{density}.json" for e in ETAS
                if not any(math.isclose(e, h, rel_tol=1e-9) for h in have)]
        variants.append({"variant": variant, "words": words, "rows": rows, "missing": lost})
        missing += lost
    return {"root": str(root), "density": density, "confidence": confidence, "resamples": resamples, "seed": seed,
            "etas": list(ETAS), "variants": variants, "missing": missing}


def eta_goals(table: dict) -> list[dict]:
    """Per multiplier: whether the mean evaluation cost strictly increases with eta over :data:`ETAS` (holds /
    fails; *no data* below two values, or where the values there rise but some of :data:`ETAS` are missing),
    and the ratio cost / eta per eta (reported, no verdict).

    Parameters
    ----------
    table : dict
        From :func:`eta_table`.

    Returns
    -------
    list of dict
        ``{"id", "variant", "goal", "verdict", "numbers", "reading", "ratios": [{"eta", "ratio", "lo", "hi"}]}``.
    """
    out = []
    for v in table["variants"]:
        rows = sorted(v["rows"], key=lambda r: r["eta"])
        head = {"id": f"eta-monotone-{v['variant']}", "variant": v["variant"],
                "goal": "mean evaluation cost strictly increases with eta over " + ", ".join(
                    f"{e:g}" for e in sorted(table["etas"]))}
        ratios = [{"eta": r["eta"], "ratio": r["ratio"]["mean"], "lo": r["ratio"]["lo"], "hi": r["ratio"]["hi"]}
                  for r in rows]
        numbers = "; ".join(f"η = {r['eta']:g}: {D.interval_text(r['cost'])} (cost/η "
                            f"{D.number_text(r['ratio']['mean'], 2)})" for r in rows)
        if len(rows) < 2:
            out.append({**head, "verdict": "no data", "numbers": numbers or "—", "ratios": ratios,
                        "reading": "cannot be checked: fewer than two eta values evaluated (missing: "
                                   + (", ".join(v["missing"]) or "—") + ")"})
            continue
        means = [r["cost"]["mean"] for r in rows]
        rising = all(a < b for a, b in zip(means, means[1:]))
        ends = separated((rows[0]["cost"]["lo"], rows[0]["cost"]["hi"]), (rows[-1]["cost"]["lo"],
                                                                            rows[-1]["cost"]["hi"]))
        ratio = [r["ratio"]["mean"] for r in rows]
        reading = (f"the mean cost {'rises' if rising else 'does not rise monotonically'} with eta; the intervals "
                   f"of η = {rows[0]['eta']:g} and η = {rows[-1]['eta']:g} {'are separated' if ends else 'overlap'}"
                   + _ends_text(rows[0]["cost"]["per_seed"], rows[-1]["cost"]["per_seed"])
                   + f"; cost/η ranges {min(ratio):.2f}–{max(ratio):.2f}"
                   + (" (below 1 everywhere: the policies stay under their limit at evaluation)" if max(ratio) < 1
                      else ""))
        if v["missing"]:
            reading += f"; only {len(rows)} of {len(table['etas'])} values (missing: {', '.join(v['missing'])})"
        # rising over the values there is not rising over all four: that needs the missing ones
        verdict = "fails" if not rising else "no data" if v["missing"] else "holds"
        out.append({**head, "verdict": verdict, "numbers": numbers, "ratios": ratios, "reading": reading})
    return out




def _ends_text(low: list[float], high: list[float]) -> str:
    """Welch's one-sided test that the tightest limit's seeds cost less than the loosest's, and its power for
    the smallest effect of interest, in words ("" with fewer than two seeds a side)."""
    if min(len(low), len(high)) < 2:
        return ""
    p = welch_test(low, high, "less").p
    power = power_statement(low, high, SMALLEST_EFFECTS["cost"])
    need = (f"about {power['seeds_for_80']} per limit would give 80 %" if power["seeds_for_80"] is not None
            else "no practical number of seeds gives 80 %")
    return (f" (Welch's one-sided p = {p:.2g}; for a smallest effect of interest of {power['effect']:g} in cost, the "
            f"test on {power['seeds']} seeds per limit has a power of {100 * power['power']:.0f} % at this spread "
            f"between seeds, and {need})")


def eta_markdown(table: dict, goals: list[dict], command: str = "", date: str = "") -> str:
    """The eta study's table and goals as Markdown."""
    cov = D.pct(table["confidence"])
    lines = [f"### Achieved cost against the cost limit η at {table['density']} density", ""]
    if command or date:
        lines += [f"Written by `{command}` on {date}." if command else f"Written on {date}.", ""]
    lines += [f"| multiplier | η | seeds | episodes | cost [{cov}] | cost / η | success % [{cov}] | "
              f"merge s [{cov}] | final λ |", "|---|---|---|---|---|---|---|---|---|"]
    for v in table["variants"]:
        for r in sorted(v["rows"], key=lambda r: r["eta"]):
            eps = "/".join(str(e) for e in sorted(set(r["episodes"])))
            lines.append(f"| {v['variant']} | {r['eta']:g} | {' '.join(map(str, r['seeds']))} | {eps} per seed | "
                         f"{D.interval_text(r['cost'])} | {D.interval_text(r['ratio'], 2)} | "
                         f"{D.interval_text(r['success'], 1)} | "
                         f"{D.interval_text(r['time_to_merge'], 2)} | {D.number_text(r['final_lambda']['mean'], 3)} |")
        if not v["rows"]:
            lines.append(f"| {v['variant']} | — | — | — | — | — | — | — | — |")
    lines += ["", "| multiplier | goal | verdict | numbers | reading |", "|---|---|---|---|---|"]
    lines += [f"| {g['variant']} | {g['goal']} | **{g['verdict']}** | {g['numbers']} | {g['reading']} |"
              for g in goals]
    lines += ["", "Multipliers: " + "; ".join(f"{k}: {w}" for k, w in ETA_VARIANTS.items()) + ". Cost, success %, "
              f"merge s: means over seeds of one value per seed with the Student t {cov} interval over those values "
              "(the training seed is the unit of replication; a rate clipped to [0, 100] %, a cost to ≥ 0); cost / η "
              "divides the cost and its interval by η; final λ is the mean over seeds of the last `lambda` of "
              "log.csv."]
    if table["missing"]:
        lines += ["", "Missing (no evaluation found): " + ", ".join(table["missing"]) + "."]
    return "\n".join(lines) + "\n"


def write_eta_report(root: str | os.PathLike, out_dir: str | os.PathLike | None = None, density: str = "medium",
                     confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                     seed: int = 0) -> dict[str, Path]:
    """Write ``eta.md`` and ``eta.json`` (the table, the goals, the command, the date, the commit) atomically;
    groups without runs are named in both, not fatal.

    Parameters
    ----------
    root : path
        The data root (:func:`eta_table`).
    out_dir : path, optional
        Where the files go (created if missing); default ``root/sensitivity/``.
    density, confidence, resamples, seed
        As :func:`eta_table`.

    Returns
    -------
    dict
        ``{"md", "json"} -> path``.
    """
    root = Path(root)
    table = eta_table(root, density, confidence, resamples, seed)
    return D.write_report(Path(out_dir) if out_dir is not None else root / "sensitivity", "eta", table,
                          eta_goals(table), eta_markdown)


__all__ = ["ETAS", "ETA_VARIANTS", "eta_goals", "eta_markdown", "eta_table", "write_eta_report"]
