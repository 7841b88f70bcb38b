"""The campaign's figures (mergestudy.figures.campaign_figures, `mergelab plot DIR --all`) and the numbers under them
(mergestudy.tables.curves), on a tiny synthetic campaign directory."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from PIL import Image
from scipy import stats

from mergelab.sim.density import DENSITY_NAMES
from mergestudy.tables import curves as C
from mergestudy.tables import results_table as R
from mergelab.ui import cli
from mergestudy.figures import campaign_figures as K

matplotlib.use("Agg")
T1 = stats.t.ppf(0.975, 1)  # Student-t quantiles of two and three seeds
T2 = stats.t.ppf(0.975, 2)


def _csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _report(path: Path, success: float, costs: list[float], agent: str | None = None) -> None:
    rows = [{"seed": 100000 + i, "return": 10.0, "cost": c, "success": c <= 0.5, "crashed": c > 0.5,
             "merged": True, "time": 11.0, "time_to_merge": 5.0, "steps": 22} for i, c in enumerate(costs)]
    rep = {"method": agent or "x", "episodes": len(rows), "seed_base": 100000, "per_episode": rows,
           "metrics": {"success_rate": success, "collision_rate": (100.0 - success) / 100.0,
                       "average_cost": float(np.mean(costs)), "average_time": 11.0}}
    if agent:
        rep["agent"] = agent
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rep))


def _run(d: Path, label: str, k: float, success: dict[str, float], collisions=(1, 3, 6)) -> None:
    """A finished run: three log rows (return k, 2k, 3k), two evaluation rows, reports at the densities given."""
    _csv(d / "log.csv", [{"env_steps": s, "episodes": 10 * (i + 1), "return": k * (i + 1), "cost": 0.1 * k,
                          "success": 0.5, "crash": 0.1, "lambda": 1.0, "crashes_total": collisions[i]}
                         for i, s in enumerate((1000, 2000, 3000))])
    _csv(d / "eval_log.csv", [{"env_steps": s, "episodes": 4, "success_rate": 50.0 + k, "collision_rate": 0.1,
                               "average_cost": 0.2, "average_time": 11.0, "average_time_to_merge": 5.0}
                              for s in (1500, 3000)])
    (d / "config.json").write_text(json.dumps({"label": label}))
    (d / "policy.pt").write_bytes(b"weights")
    for density, rate in success.items():
        _report(d / f"eval_{density}.json", rate, [0.0, 0.0, 0.2, 1.0])


ALL = {"low": 99.0, "medium": 96.0, "high": 90.0}


@pytest.fixture
def campaign(tmp_path):
    root = tmp_path / "campaign"
    for seed, (k, sr) in enumerate(((1.0, 90.0), (3.0, 96.0), (5.0, 99.0))):
        _run(root / "results" / "sacd-lag-tm" / f"seed{seed}", "SACD-λ-TM", k,
             {"low": 100.0, "medium": sr, "high": 94.0}, collisions=(seed, seed + 2, seed + 4))
    for seed in (0, 1):
        _run(root / "results" / "sacd" / f"seed{seed}", "SACD", 2.0, ALL, collisions=(5, 20, 40))
        _run(root / "sensitivity" / "sigma1" / f"seed{seed}", "SACD-λ-TM", 1.0, {"medium": 80.0 + 10 * seed})
        _run(root / "sensitivity" / "sigma10" / f"seed{seed}", "SACD-λ-TM", 1.0, {"medium": 70.0})
        _run(root / "generalisation" / "train-low" / f"seed{seed}", "SACD-λ-TM", 1.0,
             {"low": 98.0 + seed, "medium": 90.0, "high": 80.0})
        _run(root / "shield" / "none" / f"seed{seed}", "SACD-λ", 1.0, {}, collisions=(10, 20, 30 + seed))
    _report(root / "results" / "gap" / "eval_medium.json", 98.5, [0.0, 0.0, 0.0, 0.6], agent="gap")
    return root


# ---------------------------------------------------------------- the numbers
def test_seed_band_is_the_t_interval_on_the_union_of_steps():
    band = C.seed_band([np.array([0, 10]), np.array([0, 10, 20])],
                       [np.array([1.0, 3.0]), np.array([3.0, 5.0, 7.0])])
    assert list(band["env_steps"]) == [0, 10, 20] and list(band["n"]) == [2, 2, 1]
    assert np.allclose(band["mean"], [2.0, 4.0, 7.0])
    half = T1 * np.sqrt(2.0) / np.sqrt(2.0)  # sample std of (1, 3) is sqrt 2
    assert np.allclose(band["lower"][:2], [2.0 - half, 4.0 - half])
    assert np.allclose(band["upper"][:2], [2.0 + half, 4.0 + half])
    assert np.isnan(band["lower"][2]) and np.isnan(band["upper"][2])  # one seed: no interval


def test_final_metrics_are_mean_and_t_interval_over_seeds(campaign):
    runs = R.discover_runs(campaign / "results")
    final = C.final_metrics(runs, R.load_evaluations(runs, ["medium"]), "medium")
    assert list(final) == ["sacd", "sacd-lag-tm", "gap"]
    tm = final["sacd-lag-tm"]["success_rate"]
    assert list(tm["values"]) == [90.0, 96.0, 99.0] and tm["n"] == 3
    half = T2 * np.std([90.0, 96.0, 99.0], ddof=1) / np.sqrt(3)
    assert tm["mean"] == pytest.approx(95.0)
    assert (tm["lower"], tm["upper"]) == (pytest.approx(95.0 - half), 100.0)  # clipped: a rate lies in [0, 100] %
    assert final["gap"]["success_rate"]["n"] == 1 and np.isnan(final["gap"]["success_rate"]["lower"])


def test_collision_curves_average_the_seeds_counts(campaign):
    curves = C.collision_curves(R.discover_runs(campaign / "results"))
    assert list(curves) == ["sacd", "sacd-lag-tm"]  # the hand-written driver has no training
    tm = curves["sacd-lag-tm"]
    assert tm["finals"] == [4, 5, 6] and list(tm["env_steps"]) == [1000, 2000, 3000]
    assert np.allclose(tm["collisions"]["mean"], [1.0, 3.0, 5.0])
    assert np.allclose(tm["collisions"]["upper"] - tm["collisions"]["mean"], T2 * 1.0 / np.sqrt(3))


def test_eval_log_curves(campaign):
    curves = C.training_curves(R.discover_runs(campaign / "results"), K.EVAL_FIGURE_COLUMNS, log_name="eval_log.csv")
    assert list(curves["sacd-lag-tm"]["env_steps"]) == [1500, 3000]
    assert np.allclose(curves["sacd-lag-tm"]["success_rate"]["mean"], [53.0, 53.0])  # 50 + (1, 3, 5)


def test_the_main_runs_stand_in_for_sigma_5_and_train_medium(campaign):
    groups = C.parameter_groups(campaign, "sigma")
    assert [(v, key, len(runs)) for v, key, runs in groups] == [(1.0, "sigma1", 2), (5.0, "sigma5", 3),
                                                                (10.0, "sigma10", 2)]
    assert groups[1][2][0].label == "σ = 5 (main runs)" and groups[0][2][0].label == "σ = 1"
    assert C.parameter_groups(campaign, "eta") == []
    with pytest.raises(ValueError, match="parameter='rho'"):
        C.parameter_groups(campaign, "rho")
    gen = C.generalisation_groups(campaign)
    assert [(d, len(runs)) for d, runs in gen] == [("low", 2), ("medium", 3)]
    runs = [r for _, rs in gen for r in rs]
    grid = C.generalisation_grid(gen, R.load_evaluations(runs, DENSITY_NAMES))
    assert grid["train"] == ["low", "medium"] and grid["test"] == ["low", "medium", "high"]
    assert np.allclose(grid["mean"], [[98.5, 90.0, 80.0], [100.0, 95.0, 94.0]])
    assert grid["n"].tolist() == [[2, 2, 2], [3, 3, 3]]
    half = T1 * np.std([98.0, 99.0], ddof=1) / np.sqrt(2)
    assert grid["lower"][0, 0] == pytest.approx(98.5 - half) and grid["upper"][0, 0] == 100.0  # clipped at 100 %


# ---------------------------------------------------------------- the pictures
def _valid_png(path: Path) -> tuple[int, int]:
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.format == "PNG"
        return im.size


def test_plot_campaign_draws_every_figure_whose_inputs_exist(campaign):
    (campaign / "figures").mkdir()
    (campaign / "figures" / "cost_histogram.png").write_bytes(b"old")  # replaced
    drawn = {d.name: d for d in K.plot_campaign(campaign, smooth=2)}
    assert list(drawn) == list(K.CAMPAIGN_FIGURES)
    absent = {"eta_final", "eta_training", "dial_pareto", "dial_tight_pareto", "eta_cost"}
    for name, d in drawn.items():
        if name in absent:
            assert d.path is None and not (campaign / "figures" / f"{name}.png").exists()
            want = {"dial_pareto": "dial/risk<r>", "dial_tight_pareto": "dial-tight/"}.get(name, "sensitivity/eta<value>")
            assert want in d.note
            assert d.line().startswith(f"no {name}.png: needs")
            continue
        assert d.path == campaign / "figures" / f"{name}.png", name
        w, h = _valid_png(d.path)
        assert 300 < w < 2500 and 150 < h < 1200 and d.path.stat().st_size < 200_000, (name, w, h)
    assert "missing dueling-dqn, ppo" in drawn["training_comparative"].note
    assert "missing sacd-lag, sacd-lag-m, sacd-lag-simple" in drawn["training_ablation"].note
    assert drawn["generalisation"].note == ""
    assert not list((campaign / "figures").glob(".*"))  # no temporary file left behind


def test_a_campaign_without_studies_reports_them_missing(tmp_path):
    root = tmp_path / "c"
    _run(root / "results" / "sacd-lag-tm" / "seed0", "SACD-λ-TM", 1.0, {"medium": 99.0})
    drawn = {d.name: d for d in K.plot_campaign(root)}
    for name in ("sigma_final", "sigma_training", "generalisation", "shield_collisions"):
        assert drawn[name].path is None and not (root / "figures" / f"{name}.png").exists(), name
    assert "two or more sigma values" in drawn["sigma_final"].note
    assert "eval_medium.json" in drawn["sigma_final"].note
    assert drawn["training_comparative"].path is not None
    assert drawn["eval_ablation"].path is not None  # the one method there is drawn
    (root / "figures" / "generalisation.png").write_bytes(b"from before")
    note = {d.name: d.note for d in K.plot_campaign(root)}["generalisation"]
    assert note.endswith("generalisation.png is left from an earlier run")


def test_figure_functions_draw_what_they_are_given(campaign):
    import matplotlib.pyplot as plt

    runs = R.discover_runs(campaign / "results")
    fig, missing = K._set_figure(runs, "comparative", "training", 1, 0.95, {})
    assert missing == ["dueling-dqn", "ppo"]
    assert [ax.get_title() for ax in fig.axes] == ["average reward", "average cost", "success ratio", "crash ratio"]
    assert len(fig.axes[0].lines) == 2 and "Student-t" in fig._suptitle.get_text()
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["SACD (2 seeds)", "SACD-λ-TM (3 seeds)"]
    plt.close(fig)
    fig = K.plot_collision_bands(C.collision_curves(runs))
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == [
        "SACD (2 seeds; final 40, 40)", "SACD-λ-TM (3 seeds; final 4, 5, 6)"]
    plt.close(fig)
    gen = C.generalisation_groups(campaign)
    grid = C.generalisation_grid(gen, R.load_evaluations([r for _, rs in gen for r in rs], DENSITY_NAMES))
    fig = K.plot_generalisation(grid)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert len(texts) == 6 and texts[0].startswith("98.5 %\n[") and texts[0].endswith("2 seeds")
    assert texts[3] == "100.0 %\n[100.0, 100.0]\n3 seeds"  # three seeds at 100 %: an interval of width 0
    assert texts[4].startswith("95.0 %\n[") and texts[4].endswith("3 seeds")
    plt.close(fig)


# ---------------------------------------------------------------- the command
def test_plot_all_command(campaign, capsys):
    assert cli.main(["plot", str(campaign), "--all", "--smooth", "2"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(K.CAMPAIGN_FIGURES)
    assert lines[0].startswith(f"wrote {campaign / 'figures' / 'training_comparative.png'} (missing dueling-dqn")
    assert [ln.split(".png")[0].split("/")[-1] for ln in lines if ln.startswith("no ")] == [
        "no eta_final", "no eta_training", "no dial_pareto", "no dial_tight_pareto", "no eta_cost"]
    assert _valid_png(campaign / "figures" / "generalisation.png")
    assert not (campaign / "training_curves.png").exists()  # the sweep figures are not drawn by --all


def _refused(argv: list[str], capsys, text: str) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and text in err, err


def test_plot_all_refuses_bad_input_before_drawing(campaign, tmp_path, capsys):
    _refused(["plot", str(tmp_path / "nodir"), "--all"], capsys, "DIR '")
    (tmp_path / "empty").mkdir()
    _refused(["plot", str(tmp_path / "empty"), "--all"], capsys, "expected a campaign directory")
    _refused(["plot", str(campaign), "--all", "--smooth", "0"], capsys, "--smooth 0")
    _refused(["plot", str(campaign), "--all", "--density", "dense"], capsys, "--density 'dense'")
    bad = campaign / "sensitivity" / "sigma1" / "seed0" / "eval_log.csv"
    good = bad.read_text()
    bad.write_text("env_steps,success_rate\n10,50\n")
    _refused(["plot", str(campaign), "--all"], capsys, "eval_log.csv: expected an evaluation log with the columns")
    bad.write_text(good)
    (campaign / "generalisation" / "train-low" / "seed0" / "log.csv").write_text("a,b\n1,2\n")
    _refused(["plot", str(campaign), "--all"], capsys, "log.csv: expected a training log")
    assert not (campaign / "figures").exists()  # nothing drawn
    (campaign / "generalisation" / "train-low" / "seed0" / "log.csv").unlink()
    (campaign / "figures").write_text("a file")
    _refused(["plot", str(campaign), "--all"], capsys, "is a file")
    assert (campaign / "figures").read_text() == "a file"


def test_plot_without_all_still_draws_one_sweep(campaign, capsys):
    assert cli.main(["plot", str(campaign / "results")]) == 0
    assert _valid_png(campaign / "results" / "training_curves.png")
    assert not (campaign / "figures").exists()
