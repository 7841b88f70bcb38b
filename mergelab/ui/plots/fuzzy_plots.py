"""Pictures of the fuzzy cost limit: membership functions, aggregation, the eta surface.

A face module (matplotlib): every number drawn comes from :mod:`mergelab.core.fuzzy`.
Each function draws into given axes (or a new figure) and returns the figure.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from mergelab.core import fuzzy
from mergelab.core.fuzzy import FuzzyCostLimit, LinguisticVariable

# The paper's aggregation figure draws large / medium / small in black / red / blue.
SET_COLOURS = {"small": "tab:blue", "medium": "tab:red", "large": "black"}
INPUT_COLOURS = ("tab:green", "tab:orange", "tab:purple")


def _variable(ax, var: LinguisticVariable, colours, xlabel: str, n: int = 501) -> None:
    x = np.linspace(var.low, var.high, n)
    for s, colour in zip(var.sets, colours):
        ax.plot(x, s(x), color=colour, label=s.name)
    ax.set(xlabel=xlabel, ylabel="membership", xlim=(var.low, var.high), ylim=(-0.02, 1.05))
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize="small", frameon=False)


def plot_memberships(system: FuzzyCostLimit | None = None, axes=None):
    """The paper's membership-function figure: risk level, traffic density, cost limit."""
    system = system or fuzzy.DEFAULT
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.5), constrained_layout=True)
    fig = axes[0].figure
    _variable(axes[0], system.risk, INPUT_COLOURS, "(a) risk level (%)")
    _variable(axes[1], system.density, INPUT_COLOURS, "(b) traffic density")
    eta_colours = [SET_COLOURS.get(n, c) for n, c in zip(system.eta.names, INPUT_COLOURS)]
    _variable(axes[2], system.eta, eta_colours, "(c) cost limit $\\eta$")
    return fig


def plot_aggregation(density: float, risk: float, system: FuzzyCostLimit | None = None, ax=None):
    """The paper's aggregation figure: output sets (dashed), clipped sets (grey), their union and centroid."""
    system = system or fuzzy.DEFAULT
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
    u = system.universe
    strengths = system.firing_strengths(density, risk)
    for s in system.eta.sets:
        colour = SET_COLOURS.get(s.name, "grey")
        ax.plot(u, s(u), "--", color=colour, lw=1, label=f"{s.name} (strength {float(strengths[s.name]):.2f})")
        ax.fill_between(u, np.minimum(s(u), strengths[s.name]), color="grey", alpha=0.35, lw=0)
    _, mu = system.aggregate(density, risk)
    eta = system.cost_limit(density, risk)
    ax.plot(u, mu, color="dimgrey", lw=2, label="union (aggregated set)")
    ax.axvline(eta, color="tab:green", lw=2, label=f"centroid $\\eta$ = {eta:.4f}")
    ax.set(xlabel="cost limit $\\eta$", ylabel="membership", xlim=(u[0], u[-1]), ylim=(0, 1.05),
           title=f"density {float(density):g}, risk {float(risk):g} %")
    ax.legend(fontsize="small", loc="upper left")
    return ax.figure


def plot_surface(system: FuzzyCostLimit | None = None, n: int = 101, ax=None, show_wiggles: bool = True):
    """eta(density, risk) as a heat map; optionally mark where it is not monotone."""
    system = system or fuzzy.DEFAULT
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    rho, risk, eta = fuzzy.surface(n, n, system)
    image = ax.pcolormesh(risk, rho, eta, shading="auto", cmap="viridis", vmin=system.eta.low, vmax=system.eta.high)
    ax.contour(risk, rho, eta, levels=np.linspace(0.02, 0.08, 7), colors="white", linewidths=0.6)
    if show_wiggles:
        v = fuzzy.monotonicity_violations(rho, risk, eta)
        up, down = v["density_up"], v["risk_down"]
        ax.scatter(up[:, 1], up[:, 0], s=2, color="tab:red", label="eta rises with density")
        ax.scatter(down[:, 1], down[:, 0], s=2, color="tab:orange", label="eta falls with risk")
        if len(up) or len(down):
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize="small", markerscale=4)
    ax.figure.colorbar(image, ax=ax, label="cost limit $\\eta$")
    ax.set(xlabel="risk level (%)", ylabel="traffic density")
    return ax.figure
