"""Pictures: road plan, frames, animation, GIF, and the render command."""

import gymnasium as gym
import matplotlib
import numpy as np
import pytest
from PIL import Image

import mergelab  # noqa: F401
from mergelab.core import actions as A
from mergelab.ui.plots import road as plots
from mergelab.ui.cli import main
from mergelab.agents.policies import always

matplotlib.use("Agg")


def test_draw_road_shows_every_vehicle_and_the_ego():
    env = gym.make("mergelab/OnRampMerge-v0")
    env.reset(seed=0)
    ax = plots.draw_road(env, xlim=(0, 1200), predicted={"pred": np.array([[625, 11.5], [630, 11.0]])})
    # one rectangle per traffic vehicle, the obstacle and the ego
    n_rect = sum(type(p).__name__ == "Rectangle" for p in ax.patches)
    assert n_rect == 11 + 1 + 1
    assert any(line.get_label() == "pred" for line in ax.get_lines())


def test_record_episode_frames_are_real_pictures():
    env = gym.make("mergelab/OnRampMerge-v0", render_mode="rgb_array", config={"density": "low"})
    frames, summary = plots.record_episode(env, always(A.IDLE), seed=1)
    # one frame at reset, then 5 simulation steps per decision
    assert len(frames) == 1 + 5 * len(summary["actions"])
    f = frames[-1]
    assert f.ndim == 3 and f.shape[2] == 3 and f.dtype == np.uint8
    assert f.std() > 5  # not a black (SDL "dummy") frame
    assert summary["crashed"]
    html = plots.episode_html(frames[:4], captions=["a", "b"])
    # an inline GIF: plays offline, no JavaScript player and nothing fetched from the internet
    assert html.startswith('<img src="data:image/gif;base64,') and "<script" not in html and "http" not in html
    import base64
    import io

    with Image.open(io.BytesIO(base64.b64decode(html.split("base64,")[1].split('"')[0]))) as gif:
        assert gif.n_frames == 4
        gif.seek(1)
        captioned = np.asarray(gif.convert("RGB"))
    # the caption is written onto the frame: its corner differs from the plain frame's
    assert np.abs(captioned[:12, :40].astype(int) - frames[1][:12, :40].astype(int)).max() > 30


def test_record_episode_needs_rgb_array():
    env = gym.make("mergelab/OnRampMerge-v0")
    with pytest.raises(ValueError, match="rgb_array"):
        plots.record_episode(env, always(A.IDLE), seed=0)


def test_render_command_writes_a_gif(tmp_path, capsys):
    out = tmp_path / "sub" / "merge.gif"
    assert main(["render", "--policy", "idle", "--density", "low", "--seed", "0", "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames > 10
    assert "wrote" in capsys.readouterr().out
    assert not [p for p in out.parent.iterdir() if p.name != "merge.gif"]  # no temporary left behind


def test_render_command_rejects_bad_input(capsys):
    assert main(["render", "--policy", "nonsense"]) == 2
    assert "nonsense" in capsys.readouterr().err
    assert main(["render", "--density", "2.0"]) == 2
    assert "2.0" in capsys.readouterr().err


def test_every_subcommand_has_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    from mergelab.ui.cli import command_names

    assert {"bench", "render", "fuzzy", "train", "evaluate", "sweep", "table", "plot"} <= set(command_names())
    for name in command_names():
        assert name in text
        with pytest.raises(SystemExit):
            main([name, "--help"])
        assert "usage" in capsys.readouterr().out


def test_animation_html_is_an_offline_gif():
    import base64
    import io

    import matplotlib.pyplot as plt
    from matplotlib import animation

    fig, ax = plt.subplots()
    line, = ax.plot([0, 1], [0, 0])

    def update(k):
        line.set_ydata([0, k])
        return (line,)

    anim = animation.FuncAnimation(fig, update, frames=3, interval=250)
    html = plots.animation_html(anim)
    plt.close(fig)
    assert html.startswith('<img src="data:image/gif;base64,') and "http" not in html and "<script" not in html
    with Image.open(io.BytesIO(base64.b64decode(html.split("base64,")[1].split('"')[0]))) as gif:
        assert gif.n_frames == 3
    with pytest.raises(ValueError, match="fps"):
        plots.animation_html(anim, fps=0)
