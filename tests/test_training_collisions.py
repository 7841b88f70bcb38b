"""Cumulative training collisions: from crashes_total or from an older log's crash and episodes; the figure."""

import csv
from pathlib import Path

import numpy as np
import pytest

from mergestudy.tables import curves as C
from mergestudy.figures import sweep_figures as PR

DATA = Path(__file__).resolve().parents[1] / "data"


def _log(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


OLD = [  # crash: the fraction of the epoch's episodes that collided; episodes: cumulative
    {"env_steps": 1000, "episodes": 4, "return": 1.0, "cost": 0.1, "crash": 0.5},
    {"env_steps": 2000, "episodes": 10, "return": 1.0, "cost": 0.1, "crash": 1 / 3},
    {"env_steps": 3000, "episodes": 10, "return": 1.0, "cost": 0.1, "crash": "nan"},  # no episode ended
    {"env_steps": 4000, "episodes": 15, "return": 1.0, "cost": 0.1, "crash": 0.2},
]


def test_cumulative_collisions_from_an_old_log(tmp_path):
    _log(tmp_path / "log.csv", OLD)
    steps, total = PR.cumulative_collisions(C.read_log(tmp_path / "log.csv"))
    assert list(steps) == [1000, 2000, 3000, 4000]
    assert list(total) == [2, 4, 4, 5]


def test_crashes_total_is_used_when_present(tmp_path):
    rows = [{**r, "crashes_total": t} for r, t in zip(OLD, [3, 3, 7, 8])]  # not what crash would give
    _log(tmp_path / "log.csv", rows)
    assert list(PR.cumulative_collisions(C.read_log(tmp_path / "log.csv"))[1]) == [3, 3, 7, 8]
    with pytest.raises(ValueError, match="expected crashes_total, or crash and episodes"):
        PR.cumulative_collisions({"env_steps": np.array([1.0]), "crash": np.array([0.0])})


def test_the_committed_run_accumulates_to_whole_collisions():
    log = C.read_log(DATA / "results" / "sacd-lag-tm" / "seed0" / "log.csv")
    _, total = PR.cumulative_collisions(log)
    assert np.all(np.diff(total) >= 0) and total[-1] > 0
    exact = np.nan_to_num(log["crash"]) * np.diff(np.concatenate([[0], log["episodes"]]))
    assert np.allclose(exact, np.round(exact), atol=1e-6)  # a mean over n episodes times n is a count
    assert total[-1] == pytest.approx(exact.sum())


def test_plot_command_draws_one_line_per_run(tmp_path, capsys):
    from mergelab.ui import cli

    for group, seed, crash in (("none", 0, None), ("none", 1, 1.0), ("horizon", 0, 0.0)):
        d = tmp_path / group / f"seed{seed}"
        _log(d / "log.csv", [{**r, "crash": r["crash"] if crash is None or r["crash"] == "nan" else crash}
                             for r in OLD])
        (d / "policy.pt").write_bytes(b"weights")
    _log(tmp_path / "other" / "seed0" / "log.csv", [{"env_steps": 10, "return": 0.0, "cost": 0.0, "crash": 0.0}])
    assert [(label, seed) for label, seed, _ in PR.training_logs(tmp_path)] == [
        ("horizon", 0), ("none", 0), ("none", 1), ("other", 0)]
    assert cli.main(["plot", str(tmp_path), "--collisions"]) == 0
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'training_collisions.png'}" in out
    assert (tmp_path / "training_collisions.png").read_bytes()[:4] == b"\x89PNG"
    runs = [(label, seed, C.read_log(p)) for label, seed, p in PR.training_logs(tmp_path) if label != "other"]
    fig = PR.plot_cumulative_collisions(runs)
    ax = fig.axes[0]
    assert len([ln for ln in ax.lines if len(ln.get_xdata())]) == 3  # one line per run; 'other' has no episodes
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["horizon: 0", "none: 5, 15"]
