"""The risk dial: from a person's risk preference and the traffic to the merge the car performs (ipywidgets).

A thin face over :func:`run_merge`, which picks the policy for a risk level
(the risk-conditioned one, or the nearest of the per-level policies), runs one
shielded episode and returns its frames and metrics. Given the measured dial
(:func:`mergestudy.studies.risk_dial.dial_table`), the widget also draws where the chosen
risk level sits on the measured cost / time-to-merge picture
(:func:`dial_position`), with the episode just driven beside it.
"""

from __future__ import annotations

import os
from pathlib import Path

import gymnasium as gym
import ipywidgets as widgets
from IPython.display import display

from mergelab.core import fuzzy
from mergelab.ui.plots import road as plots
from mergelab.training.evaluation import load_policy_fn, load_policy_file
from mergelab.sim.density import DENSITY_NAMES
from mergelab.sim.shield import ShieldWrapper


def choose_policy(risk: float, conditioned: str | os.PathLike | None = None,
                  per_level: dict[float, str | os.PathLike] | None = None) -> tuple[Path, str]:
    """The policy file for a risk level: the risk-conditioned one if given, else the per-level policy
    whose risk is nearest. Returns (path, how it was chosen)."""
    fuzzy.cost_limit(0.75, risk)  # validates risk
    if conditioned is not None:
        return Path(conditioned), f"risk-conditioned policy at risk {risk:.0f} %"
    if not per_level:
        raise ValueError("choose_policy needs a risk-conditioned policy or per-level policies")
    level = min(per_level, key=lambda r: abs(r - risk))
    return Path(per_level[level]), f"per-level policy trained for risk {level:.0f} % (nearest to {risk:.0f} %)"


def run_merge(risk: float, density="medium", seed: int = 0, conditioned=None, per_level=None,
              render: bool = True) -> dict:
    """One greedy, shielded episode of the policy chosen for ``risk``, its cost counted as the policy was
    trained (the paper's cost, plus the tight-merge term for a policy trained with it).

    Returns ``{"frames", "summary", "eta", "rho", "policy", "how"}``.
    """
    path, how = choose_policy(risk, conditioned, per_level)
    loaded = load_policy_file(path)
    policy = load_policy_fn(loaded, risk=risk if loaded.meta.get("risk_conditioned") else None)
    # the shield look-ahead it learned behind, and the cost it learned to keep (e.g. with the tight-merge
    # term), so that the episode's cost is counted as the dial's report counts it
    trained = {"cost": loaded.meta["trained_cost"]} if "trained_cost" in loaded.meta else {}
    env = gym.make("mergelab/OnRampMerge-v0", render_mode="rgb_array" if render else None,
                   config={"density": density, **policy.env_config, **trained})
    env = ShieldWrapper(env, predictor=loaded.shield or "mpc")
    if render:
        frames, summary = plots.record_episode(env, policy, seed=seed)
    else:
        from mergelab.agents.policies import run_episode

        frames, summary = [], run_episode(env, policy, seed=seed)
    rho = float(env.unwrapped.rho)
    return {"frames": frames, "summary": summary, "eta": float(fuzzy.cost_limit(rho, risk)), "rho": rho,
            "policy": str(path), "how": how}


def time_to_merge(summary: dict) -> float | None:
    """An episode summary's time to merge [s]: the time of its first decision that ends on the main lane
    (as :mod:`mergelab.training.evaluation` counts it), None if it never merged."""
    return next((float(i["time"]) for i in summary.get("infos", ()) if i.get("merged")), None)


def dial_position(table: dict, kind: str, risk: float) -> dict | None:
    """The measured level of the dial policy ``kind`` (``"per-level"`` or ``"conditioned"``) nearest to
    ``risk``: ``{"risk", "cost", "time_to_merge"}`` (means over seeds), or None if ``kind`` has no
    measured level. ``table`` is :func:`mergestudy.studies.risk_dial.dial_table`'s."""
    fuzzy.cost_limit(0.75, risk)  # validates risk
    if kind not in table["kinds"]:
        raise ValueError(f"kind={kind!r}; expected one of {list(table['kinds'])}")
    levels = [lv for lv in table["kinds"][kind]["levels"] if lv is not None
              and lv["cost"]["mean"] is not None and lv["time_to_merge"]["mean"] is not None]
    if not levels:
        return None
    lv = min(levels, key=lambda lv: (abs(lv["risk"] - risk), lv["risk"]))
    return {"risk": lv["risk"], "cost": lv["cost"]["mean"], "time_to_merge": lv["time_to_merge"]["mean"]}


def pareto_png(table: dict, kind: str, risk: float, episode: dict | None = None) -> bytes:
    """The measured dial (:func:`mergestudy.figures.dial_figures.plot_dial_pareto`) with the level nearest to
    ``risk`` ringed and, if given, one episode's (cost, time to merge) as a star; PNG bytes."""
    import io

    import matplotlib.pyplot as plt

    from mergestudy.figures.dial_figures import plot_dial_pareto

    fig = plot_dial_pareto(table)
    ax = fig.axes[0]
    pos = dial_position(table, kind, risk)
    if pos is not None:
        ax.plot(pos["cost"], pos["time_to_merge"], "o", ms=16, mfc="none", mec="black", mew=1.5,
                label=f"{kind} policy nearest to risk {risk:.0f} % (measured at {pos['risk']} %)")
    if episode is not None and episode.get("time_to_merge") is not None:
        ax.plot(episode["cost"], episode["time_to_merge"], "*", ms=12, color="gold", mec="black",
                label="this episode")
    ax.legend(fontsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return buf.getvalue()


class RiskDial:
    """A risk slider, a density selector and a seed: compute eta, pick the policy, run and show the merge
    (and, given ``pareto``, a :func:`mergestudy.studies.risk_dial.dial_table`, where the choice sits on it)."""

    def __init__(self, conditioned=None, per_level=None, risk: float = 50, density="medium", seed: int = 0,
                 frame_step: int = 1, pareto: dict | None = None):
        self.conditioned, self.per_level, self.frame_step = conditioned, per_level, frame_step
        self.pareto = pareto
        self.risk = widgets.FloatSlider(value=risk, min=0, max=100, step=5, description="risk [%]")
        self.density = widgets.Dropdown(options=list(DENSITY_NAMES), value=density, description="traffic")
        self.seed = widgets.IntText(value=seed, description="seed", layout={"width": "160px"})
        self.button = widgets.Button(description="merge", button_style="success")
        self.button.on_click(lambda _: self.run())
        self.text = widgets.HTML()
        self.movie = widgets.Image(format="gif")
        self.picture = widgets.Image(format="png")
        self.widget = widgets.VBox([widgets.HBox([self.risk, self.density, self.seed, self.button]),
                                    self.text, widgets.HBox([self.movie, self.picture])])
        self.last: dict | None = None

    def run(self) -> dict:
        res = run_merge(self.risk.value, self.density.value, int(self.seed.value), self.conditioned,
                        self.per_level)
        s = res["summary"]
        outcome = "success" if s["success"] else ("crash" if s["crashed"] else "no merge")
        ttm = time_to_merge(s)
        merge = f", merged at {ttm:.1f} s" if ttm is not None else ""
        self.text.value = (f"rho = {res['rho']:.2f}, eta = cost_limit(rho, {self.risk.value:.0f} %) = "
                           f"<b>{res['eta']:.4f}</b>; {res['how']}<br>{outcome}{merge}, t = {s['time']:.1f} s, "
                           f"cost = {s['cost']:.2f}, return = {s['return']:.2f}")
        k = self.frame_step
        self.movie.value = plots.gif_bytes(res["frames"][::k], fps=max(1, 10 // k))
        if self.pareto is not None:
            kind = "conditioned" if self.conditioned is not None else "per-level"
            self.picture.value = pareto_png(self.pareto, kind, self.risk.value,
                                            {"cost": s["cost"], "time_to_merge": ttm})
        self.last = res
        return res

    def _ipython_display_(self):
        display(self.widget)
