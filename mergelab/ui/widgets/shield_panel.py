"""Pictures and an ipywidgets control for the action shield (lesson 05).

* :func:`stage` places the ego and a few main-lane vehicles by hand (the
  constructed states of the lesson's three situations and of the tests);
* :func:`draw_decision` draws one shield decision on the road plan of
  :func:`mergelab.ui.plots.road.draw_road`: the ego's predicted path for each action the
  rules looked at (the state ``sigma`` steps ahead starred), the stretch
  ``[x_i(0), x_i(N)]`` each vehicle sweeps, the ``d_y`` band and the ``d_x``
  bracket, the vehicle that made a rule fire in red;
* :func:`shield_animation` an episode with the raw and the executed action of
  every decision (``matplotlib.animation``; ``.to_jshtml()`` shows it inline);
* :class:`ShieldExplorer` picks a state (seed and step of an episode) and an
  action and shows whether and why the shield replaces it.

All decisions come from :class:`mergelab.sim.shield.ActionShield` (tested); this
module only draws. It builds and updates without a display.
"""

from __future__ import annotations

import ipywidgets as widgets
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import display
from matplotlib.patches import Rectangle

from mergelab.core import actions as A
from mergelab.ui.plots.road import draw_road
from mergelab.agents.policies import GapMergePolicy, random_policy
from mergelab.sim.predictors import sigma_row
from mergelab.sim.shield_names import PREDICTORS
from mergelab.sim.shield import ActionShield, ShieldDecision, ShieldWrapper

ACTION_COLOURS = {A.LEFT: "#9467bd", A.IDLE: "#7f7f7f", A.RIGHT: "#8c564b", A.FASTER: "#ff7f0e",
                  A.SLOWER: "#17becf"}
CULPRIT_COLOUR = "#d62728"
EGO_LANES = ("ramp", "merge", "main")


# ---------------------------------------------------------------- constructed states

def stage(env, *, ego_x: float, ego_lane: str = "merge", ego_speed: float = 20.0,
          others=(), ego_lateral: float = 0.0, seed: int = 0):
    """Reset ``env`` and place the ego and main-lane vehicles by hand.

    Parameters
    ----------
    env : an ``OnRampMergeEnv`` (wrapped or not).
    ego_x : the ego's x [m]; ``ego_lane`` "ramp" (the converging part, x in
        [650, 700)), "merge" (the acceleration lane, x in [700, 770]) or "main".
    ego_speed : [m/s], also the ego's reference speed.
    ego_lateral : offset [m] from the lane's centre line (negative: toward the main lane).
    others : ``[(x, speed), ...]`` of main-lane vehicles; the rest of the traffic is removed.
    seed : reset seed.

    Returns
    -------
    The unwrapped environment, ready for ``shield.decide`` or ``env.step``.
    """
    if ego_lane not in EGO_LANES:
        raise ValueError(f"ego_lane={ego_lane!r}: expected one of {list(EGO_LANES)}")
    env.reset(seed=seed)
    base = env.unwrapped
    g, road = base.geometry, base.road
    traffic = base.traffic()
    if len(others) > len(traffic):
        raise ValueError(f"others has {len(others)} vehicles; the scene has only {len(traffic)}")
    lane_index = {"ramp": ("k", "b", 0), "merge": ("b", "c", 1)}.get(ego_lane) or road.main_lane_index(ego_x)
    lane = road.network.get_lane(lane_index)
    s = ego_x - lane.start[0]
    if not -1e-9 <= s <= lane.length + 1e-9:
        raise ValueError(f"ego_x={ego_x!r} is not on the {ego_lane} lane (x in [{lane.start[0]}, "
                         f"{lane.start[0] + lane.length}])")
    _place(base.vehicle, lane, lane_index, s, ego_speed, ego_lateral)
    for v, (x, speed) in zip(traffic, others):
        index = road.main_lane_index(x)
        main = road.network.get_lane(index)
        _place(v, main, index, x - main.start[0], speed)
    for v in traffic[len(others):]:
        road.vehicles.remove(v)
    assert g.lane_width > 0  # geometry is read, not changed
    return base


def _place(vehicle, lane, lane_index, s: float, speed: float, lateral: float = 0.0) -> None:
    vehicle.position = np.array(lane.position(s, lateral), dtype=float)
    vehicle.heading = float(lane.heading_at(s))
    vehicle.speed = float(speed)
    vehicle.target_speed = float(speed)
    vehicle.lane_index = lane_index
    vehicle.lane = lane
    vehicle.target_lane_index = lane_index


def state_at(env, seed: int, step: int, policy: str = "random", predictor: str = "mpc"):
    """Run ``step`` shielded decisions of an episode (seed ``seed``) and stop there.

    ``policy``: "random" (:func:`mergelab.agents.policies.random_policy` seeded with ``seed``)
    or "gap" (:class:`mergelab.agents.policies.GapMergePolicy`). Returns ``(wrapped env,
    steps actually taken)``; an episode that ends earlier stops one decision
    before its end.
    """
    if policy not in ("random", "gap"):
        raise ValueError(f"policy={policy!r}: expected 'random' or 'gap'")
    shielded = env if isinstance(env, ShieldWrapper) else ShieldWrapper(env, predictor=predictor)
    # Find how long the episode lasts, then replay to min(step, last decision) (the env is deterministic).
    actions = _episode_actions(shielded, seed, policy, max_steps=step + 1)
    taken = min(step, len(actions) - 1)
    shielded.reset(seed=seed)
    for a in actions[:taken]:
        shielded.step(a)
    return shielded, taken


def _episode_actions(env, seed, policy, max_steps):
    pol = random_policy(seed) if policy == "random" else GapMergePolicy()
    env.reset(seed=seed)
    actions, done = [], False
    while not done and len(actions) < max_steps:
        a = int(pol(env.unwrapped))
        actions.append(a)
        _, _, te, tr, _ = env.step(a)
        done = te or tr
    return actions


# ---------------------------------------------------------------- pictures

def draw_decision(env, decision: ShieldDecision, ax=None, shield: ActionShield | None = None,
                  xlim: tuple[float, float] | None = None, title: str | None = None):
    """Draw ``decision`` (from ``shield.decide(env, action)``) on the road plan.

    Parameters
    ----------
    env : the environment in the state the decision was made in.
    decision : what the shield decided.
    ax : matplotlib axes (a new figure when None).
    shield : the shield that decided (for ``sigma``, ``d_y``, ``d_x``); default parameters if None.
    xlim : x range [m]; 60 m behind to 60 m ahead of the ego by default.
    """
    base = env.unwrapped
    p = (shield or ActionShield("simple")).params
    x_e = float(base.vehicle.position[0])
    xlim = xlim or (x_e - 60.0, x_e + 60.0)
    predicted = {f"{A.ACTION_NAMES[a]} (predicted)": s[:, :2] for a, s in decision.predicted.items()}
    ax = draw_road(base, ax=ax, xlim=xlim, predicted=predicted, show_goal=False)
    for a, states in decision.predicted.items():
        xs, ys = sigma_row(states, p.sigma)[:2]
        ax.plot([xs], [ys], marker="*", ms=13, color="black", zorder=8)
        ax.annotate(f"$\\sigma$={p.sigma}", (xs, ys), textcoords="offset points", xytext=(4, -10), fontsize=8)
    o = decision.others
    for i, (x0, xn, y0) in enumerate(zip(o["x0"], o["xN"], o["y0"])):
        if xlim[0] - 30 <= x0 <= xlim[1] + 30:
            colour = CULPRIT_COLOUR if i == decision.culprit else "#1f77b4"
            ax.plot([x0, xn], [y0 - 1.6, y0 - 1.6], color=colour, lw=3, alpha=0.6, solid_capstyle="butt",
                    zorder=6)
    if decision.culprit is not None:
        traffic = base.traffic()
        v = traffic[decision.culprit]
        ax.add_patch(Rectangle((v.position[0] - v.LENGTH / 2 - 0.5, v.position[1] - v.WIDTH / 2 - 0.5),
                               v.LENGTH + 1, v.WIDTH + 1, fill=False, ec=CULPRIT_COLOUR, lw=2, zorder=7))
    if decision.situation == 1:
        xs, ys = sigma_row(decision.predicted[A.LEFT], p.sigma)[:2]
        ax.axhspan(ys - p.d_y, ys + p.d_y, xmin=0, xmax=1, color=CULPRIT_COLOUR, alpha=0.08, zorder=1)
        ax.text(xlim[0] + 1, ys - p.d_y, f"$|y - y_e^\\sigma| \\leq d_y$ = {p.d_y} m", fontsize=8,
                color=CULPRIT_COLOUR, va="bottom")
    if decision.situation == 3:
        xs, ys = sigma_row(decision.predicted[decision.raw], p.sigma)[:2]
        ax.axvspan(xs - p.d_x, xs + p.d_x, color=CULPRIT_COLOUR, alpha=0.08, zorder=1)
        ax.text(xs, p.target_lane_y - 2.6, f"$\\pm d_x$ = {p.d_x} m", fontsize=8, ha="center",
                color=CULPRIT_COLOUR)
    verdict = (f"{A.ACTION_NAMES[decision.raw]} -> {A.ACTION_NAMES[decision.executed]} (situation "
               f"{decision.situation})" if decision.replaced else f"{A.ACTION_NAMES[decision.raw]} kept")
    ax.set_title(title or verdict, fontsize=10)
    ax.legend(loc="upper left", fontsize=7, ncol=4, bbox_to_anchor=(0, -0.25), frameon=False)
    return ax


def shield_frames(env: ShieldWrapper, policy, seed: int, n_frames: int = 12, xlim_width: float = 120.0):
    """Run a shielded episode and draw one picture per decision (raw and executed action).

    Returns ``(frames, decisions)``: RGB arrays and the :class:`ShieldDecision` of each frame.
    """
    if not isinstance(env, ShieldWrapper):
        raise ValueError(f"env={env!r}: expected a ShieldWrapper")
    env.reset(seed=seed)
    base = env.unwrapped
    frames, decisions = [], []
    fig, ax = plt.subplots(figsize=(9, 3.2), layout="constrained")
    done = False
    while not done and len(frames) < n_frames:
        raw = int(policy(base))
        decision = env.shield.decide(base, raw)
        ax.clear()
        x = float(base.vehicle.position[0])
        draw_decision(base, decision, ax=ax, shield=env.shield, xlim=(x - xlim_width / 2, x + xlim_width / 2),
                      title=f"t = {base.time:4.1f} s   raw {A.ACTION_NAMES[raw]:>6}  ->  executed "
                            f"{A.ACTION_NAMES[decision.executed]:<6}"
                            + (f"  (situation {decision.situation})" if decision.replaced else ""))
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        decisions.append(decision)
        _, _, te, tr, _ = env.step(raw)
        done = te or tr
    plt.close(fig)
    return frames, decisions


def shield_animation(env: ShieldWrapper, policy, seed: int, n_frames: int = 12, interval_ms: int = 500):
    """A ``matplotlib.animation.FuncAnimation`` of :func:`shield_frames`.

    Show it with ``HTML(mergelab.ui.plots.road.animation_html(anim))``, an inline GIF that plays
    offline (``anim.to_jshtml()`` loads its player's icons from the internet).
    """
    from matplotlib import animation

    frames, decisions = shield_frames(env, policy, seed, n_frames)
    fig, ax = plt.subplots(figsize=(9, 3.2))
    ax.axis("off")
    fig.subplots_adjust(0, 0, 1, 1)
    image = ax.imshow(frames[0])

    def update(k):
        image.set_data(frames[k])
        return (image,)

    anim = animation.FuncAnimation(fig, update, frames=len(frames), interval=interval_ms, blit=True)
    plt.close(fig)
    anim.decisions = decisions
    return anim


# ---------------------------------------------------------------- the control

class ShieldExplorer:
    """Pick a state (seed and step of an episode) and an action; see whether and why the shield replaces it.

    Parameters
    ----------
    env_fn : callable returning a fresh ``OnRampMergeEnv``.
    seed, step : the starting state.
    policy : "random" or "gap", the policy that drives the episode up to the state.

    Attributes
    ----------
    decision : the latest :class:`ShieldDecision`.
    widget : the panel (display it, or leave it as a cell's last expression).
    """

    def __init__(self, env_fn, seed: int = 0, step: int = 10, policy: str = "random") -> None:
        self.env_fn = env_fn
        self.seed = widgets.IntText(value=seed, description="seed")
        self.step = widgets.IntSlider(value=step, min=0, max=59, description="step", continuous_update=False)
        self.policy = widgets.Dropdown(options=["random", "gap"], value=policy, description="policy")
        self.action = widgets.Dropdown(options=[(n, i) for i, n in A.ACTION_NAMES.items()], value=A.LEFT,
                                       description="action")
        self.predictor = widgets.ToggleButtons(options=list(PREDICTORS), value="mpc", description="predictor")
        self.readout = widgets.HTML()
        self.out = widgets.Output()
        self.decision: ShieldDecision | None = None
        for w in (self.seed, self.step, self.policy, self.action, self.predictor):
            w.observe(self._on_change, names="value")
        self.widget = widgets.VBox([widgets.HBox([self.seed, self.step, self.policy]),
                                    widgets.HBox([self.action, self.predictor]), self.readout, self.out])
        self.update()

    def _on_change(self, _change) -> None:
        self.update()

    def update(self) -> ShieldDecision:
        """Rebuild the state, ask the shield, redraw; returns the decision."""
        env, taken = state_at(self.env_fn(), self.seed.value, self.step.value, self.policy.value,
                              self.predictor.value)
        self.env = env
        self.decision = env.shield.decide(env.unwrapped, self.action.value)
        note = "" if taken == self.step.value else f" (the episode ends earlier: shown at step {taken})"
        base = env.unwrapped
        self.readout.value = (f"<b>t = {base.time:.1f} s</b>{note}, ego at x = {base.vehicle.position[0]:.1f} m, "
                              f"{'merged' if self.decision.merged else 'not merged'}<br>{self.decision.reason}")
        self.out.clear_output(wait=True)
        with self.out:
            fig, ax = plt.subplots(figsize=(9, 3.2), layout="constrained")
            draw_decision(base, self.decision, ax=ax, shield=env.shield)
            display(fig)
            plt.close(fig)
        return self.decision

    def _ipython_display_(self) -> None:
        display(self.widget)
