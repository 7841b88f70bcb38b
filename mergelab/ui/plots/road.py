"""Pictures of the merge: a road-plan plot from the environment's state, and episode animations.

Face layer: matplotlib and highway-env's own (pygame, offscreen) renderer.
Set ``SDL_VIDEODRIVER=offscreen`` for headless rendering (``dummy`` gives black frames).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from mergelab.core import actions as A
from mergelab.core.checks import check_number

LANE_COLOUR = "#555555"
EGO_COLOUR = "#2ca02c"
TRAFFIC_COLOUR = "#1f77b4"
CRASH_COLOUR = "#d62728"


def _rect(ax, x, y, heading, length, width, **kw):
    from matplotlib.patches import Rectangle
    from matplotlib.transforms import Affine2D

    patch = Rectangle((-length / 2, -width / 2), length, width, **kw)
    patch.set_transform(Affine2D().rotate(heading).translate(x, y) + ax.transData)
    ax.add_patch(patch)
    return patch


def draw_road(env, ax=None, xlim: tuple[float, float] | None = None, predicted: dict | None = None,
              title: str | None = None, show_goal: bool = True):
    """Draw the road plan (lanes, merge zone, obstacle, goal), the traffic and the ego.

    Parameters
    ----------
    env: the environment (wrapped or not), after ``reset``.
    ax: a matplotlib axes; a new figure when None.
    xlim: the x range to show [m]; by default 200 m around the merge zone and the ego.
    predicted: optional ``{label: (N, >=2) array}`` of predicted ego positions to overlay.
    """
    import matplotlib.pyplot as plt

    env = env.unwrapped
    g = env.geometry
    if ax is None:
        _, ax = plt.subplots(figsize=(10, 2.8), layout="constrained")
    ego = env.vehicle
    if xlim is None:
        lo = min(g.ramp_start - 10, ego.position[0] - 60)
        xlim = (lo, max(g.goal_x + 20, ego.position[0] + 60))
    xs = np.linspace(*xlim, 400)
    w = g.lane_width
    # main lane edges
    ax.fill_between(xs, -w / 2, w / 2, color="#dddddd", zorder=0)
    ax.plot(xs, np.full_like(xs, -w / 2), color=LANE_COLOUR, lw=1.5)
    top = np.where((xs >= g.merge_start) & (xs <= g.merge_end), np.nan, w / 2)
    ax.plot(xs, top, color=LANE_COLOUR, lw=1.5)
    # acceleration lane (merge zone) and ramp, drawn from highway-env's lane geometry
    net = env.road.network
    for index in (("j", "k", 0), ("k", "b", 0), ("b", "c", 1)):
        lane = net.get_lane(index)
        s = np.linspace(0, lane.length, 80)
        centre = np.array([lane.position(si, 0.0) for si in s])
        upper = np.array([lane.position(si, lane.width / 2) for si in s])
        lower = np.array([lane.position(si, -lane.width / 2) for si in s])
        ax.fill_between(centre[:, 0], lower[:, 1], upper[:, 1], color="#dddddd", zorder=0)
        ax.plot(upper[:, 0], upper[:, 1], color=LANE_COLOUR, lw=1.5)
        if index != ("b", "c", 1):
            ax.plot(lower[:, 0], lower[:, 1], color=LANE_COLOUR, lw=1.5)
    ax.plot([g.merge_start, g.merge_end], [w / 2, w / 2], color=LANE_COLOUR, lw=1, ls="--")
    ax.fill_between([g.merge_start, g.merge_end], w / 2, 3 * w / 2, color="#ffd966", alpha=0.45, zorder=1,
                    label="merge zone")
    if show_goal:
        ax.axvline(g.goal_x, color="#888888", lw=1, ls=":")
        ax.text(g.goal_x, -w / 2 - 1.2, "goal", ha="center", va="top", fontsize=8, color="#555555")
    for obj in env.road.objects:
        _rect(ax, *obj.position, obj.heading, obj.LENGTH, obj.WIDTH, color="#444444", zorder=3)
    for v in env.traffic():
        if xlim[0] - 10 <= v.position[0] <= xlim[1] + 10:
            _rect(ax, *v.position, v.heading, v.LENGTH, v.WIDTH, zorder=4,
                  color=CRASH_COLOUR if v.crashed else TRAFFIC_COLOUR)
    _rect(ax, *ego.position, ego.heading, ego.LENGTH, ego.WIDTH, zorder=5,
          color=CRASH_COLOUR if ego.crashed else EGO_COLOUR, label="ego")
    for label, path in (predicted or {}).items():
        path = np.asarray(path)
        ax.plot(path[:, 0], path[:, 1], marker=".", lw=1.5, zorder=6, label=label)
    ax.set_xlim(*xlim)
    ax.set_ylim(-w / 2 - 3, w + 2 * g.ramp_amplitude + w / 2 + 2)
    ax.invert_yaxis()  # highway-env's y axis points down (the ramp is on the right)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    return ax


class _FrameGrabber:
    """Stands in for gymnasium's RecordVideo so highway-env hands over every simulation frame."""

    frames_per_sec = 10

    def __init__(self, env):
        self.env = env
        self.frames: list[np.ndarray] = []

    def _capture_frame(self):
        self.frames.append(self.env.render())


def record_episode(env, policy, seed: int | None = None, every_simulation_step: bool = True,
                   max_steps: int = 10_000) -> tuple[list[np.ndarray], dict]:
    """Run one episode of ``policy(unwrapped_env) -> action`` and return its frames and summary.

    ``env`` must have ``render_mode="rgb_array"``. With ``every_simulation_step``
    each of the 10 Hz simulation steps becomes a frame; otherwise one per decision.
    The summary holds ``actions``, ``infos``, ``return``, ``cost``, ``success``.
    """
    if env.render_mode != "rgb_array":
        raise ValueError(f"record_episode needs render_mode='rgb_array', got {env.render_mode!r}")
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    grabber = _FrameGrabber(env)
    frames = [env.render()]
    if every_simulation_step:
        base.set_record_video_wrapper(grabber)
    actions, infos = [], []
    total_r = total_c = 0.0
    done = False
    try:
        while not done and len(actions) < max_steps:
            a = int(policy(base))
            obs, r, terminated, truncated, info = env.step(a)
            frames.extend(grabber.frames)
            grabber.frames.clear()
            frames.append(env.render())
            actions.append(a)
            infos.append(info)
            total_r += r
            total_c += info["cost"]
            done = terminated or truncated
    finally:
        base._record_video_wrapper = None
    return frames, {"actions": actions, "infos": infos, "return": total_r, "cost": total_c,
                    "success": bool(info["success"]), "crashed": bool(info["crashed"]),
                    "time": float(info["time"])}


def animate(frames, fps: int = 10, captions: list[str] | None = None, width: float = 10.0):
    """A matplotlib animation of RGB frames, for saving with a writer of one's own (``anim.save``).

    To show an episode in a notebook use :func:`episode_html`: matplotlib's JavaScript player
    (``to_jshtml``) loads its button icons from the internet and shows no controls offline.
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation

    if not len(frames):
        raise ValueError("animate needs at least one frame")
    h, w = frames[0].shape[:2]
    fig, ax = plt.subplots(figsize=(width, width * h / w))
    ax.set_axis_off()
    image = ax.imshow(frames[0])
    text = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", color="white", fontsize=10,
                   bbox={"facecolor": "black", "alpha": 0.5, "pad": 2}) if captions else None
    fig.tight_layout(pad=0)

    def update(i):
        image.set_data(frames[i])
        if text is not None:
            text.set_text(captions[min(i, len(captions) - 1)])
        return (image,)

    anim = animation.FuncAnimation(fig, update, frames=len(frames), interval=1000 / fps, blit=False)
    plt.close(fig)
    return anim


def episode_html(frames, fps: int = 10, captions: list[str] | None = None, width: int | None = None) -> str:
    """An episode as an animated GIF inside one ``<img>`` tag, for ``IPython.display.HTML``.

    The GIF is embedded as a ``data:`` URL, so it plays in JupyterLab, in the rendered book and in
    a saved notebook without JavaScript and without the internet.

    Parameters
    ----------
    frames : sequence of (H, W, 3) uint8 arrays
        The pictures, e.g. from :func:`record_episode`.
    fps : int
        Frames per second of the animation.
    captions : list of str, optional
        One caption per frame (the last one repeats when there are fewer), written onto the
        frames' top-left corner (see :func:`frame_captions`).
    width : int, optional
        Shown width in pixels (default: the frames' own width, shrunk to fit the page).

    Returns
    -------
    str
        ``<img src="data:image/gif;base64,..." ...>``, looping forever.
    """
    import base64

    pictures = caption_frames(frames, captions) if captions else frames
    data = base64.b64encode(gif_bytes(pictures, fps)).decode("ascii")
    size = f' width="{int(width)}"' if width else ""
    return (f'<img src="data:image/gif;base64,{data}"{size} style="max-width:100%" '
            f'alt="animation of the merge, {len(frames)} frames at {fps} frames per second">')


def animation_html(anim, fps: float | None = None) -> str:
    """Any matplotlib ``FuncAnimation`` as an inline animated GIF (``<img src="data:image/gif;base64,...">``).

    Use it instead of ``anim.to_jshtml()``, whose player loads its button icons from the internet
    and shows no controls offline. The frames are drawn with matplotlib's Pillow writer (no
    external program). ``fps`` defaults to the animation's own interval.
    """
    import base64
    from matplotlib.animation import PillowWriter

    if fps is None:
        fps = 1000.0 / float(getattr(anim, "_interval", 200))
    check_number("fps", fps, 0, open_low=True)
    fd, tmp = tempfile.mkstemp(suffix=".gif")
    os.close(fd)
    try:
        anim.save(tmp, writer=PillowWriter(fps=fps))
        data = base64.b64encode(Path(tmp).read_bytes()).decode("ascii")
    finally:
        Path(tmp).unlink(missing_ok=True)
    return f'<img src="data:image/gif;base64,{data}" style="max-width:100%" alt="animation">'


def caption_frames(frames, captions: list[str]) -> list[np.ndarray]:
    """Copies of ``frames`` with ``captions[i]`` (the last one repeating) written top left, white on a
    dark box, with Pillow's own font (no system fonts needed)."""
    from PIL import Image, ImageDraw, ImageFont

    if not captions:
        raise ValueError("caption_frames needs at least one caption")
    out = []
    for i, frame in enumerate(frames):
        image = Image.fromarray(np.asarray(frame, dtype=np.uint8))
        font = ImageFont.load_default(size=max(10, image.height // 14))
        draw = ImageDraw.Draw(image, "RGBA")
        text = captions[min(i, len(captions) - 1)]
        left, top, right, bottom = draw.textbbox((6, 4), text, font=font)
        draw.rectangle((left - 3, top - 2, right + 3, bottom + 2), fill=(0, 0, 0, 140))
        draw.text((6, 4), text, font=font, fill=(255, 255, 255))
        out.append(np.asarray(image))
    return out


def frame_captions(summary: dict, frames_per_decision: int = 6) -> list[str]:
    """One caption per frame: time, decision taken, cost so far."""
    captions = ["t=0.0 s"]
    cost = 0.0
    for a, info in zip(summary["actions"], summary["infos"]):
        cost += info["cost"]
        shield = info.get("shield")
        name = A.ACTION_NAMES[a]
        if shield and shield.get("raw") != shield.get("executed"):
            name = f"{A.ACTION_NAMES[shield['raw']]} -> {A.ACTION_NAMES[shield['executed']]}"
        captions += [f"t={info['time']:.1f} s  {name}  cost={cost:.2f}"] * frames_per_decision
    return captions


def gif_bytes(frames, fps: int = 10) -> bytes:
    """The frames as an animated GIF in memory (for an ``ipywidgets.Image``, which plays it without JavaScript)."""
    import io

    from PIL import Image

    if not len(frames):
        raise ValueError("gif_bytes needs at least one frame")
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return buf.getvalue()


def save_gif(frames, path: str | os.PathLike, fps: int = 10) -> Path:
    """Write the frames as an animated GIF, atomically (a temporary file renamed into place)."""
    from PIL import Image

    path = Path(path)
    if not len(frames):
        raise ValueError("save_gif needs at least one frame")
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    fd, tmp = tempfile.mkstemp(suffix=".gif", dir=path.parent)
    os.close(fd)
    try:
        images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0,
                       optimize=True)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def compare_trajectories(trajectories: dict, bounds: dict | None = None):
    """Speed, acceleration, steering and yaw against time for several recorded trajectories
    (:class:`mergelab.sim.human_driver.Trajectory`), with each one's merge time marked (the paper's
    human-versus-policy figure)."""
    import matplotlib.pyplot as plt

    bounds = bounds or {"acceleration": 0.5 * 9.81, "steering": np.pi / 8}
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True, layout="constrained")
    panels = [("speed", "speed [m/s]"), ("acceleration", "acceleration [m/s²]"),
              ("steering", "steering [rad]"), ("yaw", "yaw [rad]")]
    for ax, (key, label) in zip(axes.flat, panels):
        for name, tr in trajectories.items():
            (line,) = ax.plot(tr.t, getattr(tr, key), label=name)
            if tr.merge_time is not None:
                ax.axvline(tr.merge_time, color=line.get_color(), ls=":", lw=1)
        if key in bounds:
            for sign in (-1, 1):
                ax.axhline(sign * bounds[key], color="#999999", ls="--", lw=0.8)
        ax.set_ylabel(label)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8)
    return fig
