"""An ipywidgets panel for the fuzzy cost limit (lesson 02).

Sliders for traffic density and risk level redraw the clipped output sets,
their union, the centroid and eta; two dropdowns edit one rule of Table I and
redraw the eta surface. All numbers come from :mod:`mergelab.core.fuzzy` (tested);
the pictures from :mod:`mergelab.ui.plots.fuzzy_plots`. The panel builds and updates
without a display, so notebooks that use it still run headless.
"""

from __future__ import annotations

import ipywidgets as widgets
import matplotlib.pyplot as plt
from IPython.display import display

from mergelab.core import fuzzy
from mergelab.core.fuzzy import FuzzyCostLimit
from mergelab.ui.plots.fuzzy_plots import plot_aggregation, plot_surface


class FuzzyPanel:
    """Live view of Mamdani inference for one (density, risk) and one editable rule table.

    Parameters
    ----------
    system : FuzzyCostLimit, optional
        The starting system (default :data:`mergelab.core.fuzzy.DEFAULT`); edits make copies.
    density, risk : float
        Starting slider values (default: the paper's worked example, 0.57 and 45 %).
    surface_n : int
        Grid points per axis for the surface (small keeps redraws quick).

    Attributes
    ----------
    system : FuzzyCostLimit
        The system as currently edited.
    eta : float or None
        The cost limit for the current slider values (None where no rule fires).
    widget : ipywidgets.VBox
        The panel; display it, or just leave it as a cell's last expression.
    """

    def __init__(
        self, system: FuzzyCostLimit | None = None, density: float = 0.57, risk: float = 45.0, surface_n: int = 41
    ) -> None:
        self.original = system or fuzzy.DEFAULT
        self.system = self.original
        self.surface_n = surface_n
        dv, rv = self.system.density, self.system.risk
        self.density = widgets.FloatSlider(value=density, min=dv.low, max=dv.high, step=0.01,
                                           description="density", continuous_update=False)
        self.risk = widgets.FloatSlider(value=risk, min=rv.low, max=rv.high, step=1.0,
                                        description="risk (%)", continuous_update=False)
        self.rule = widgets.Dropdown(options=[(f"IF risk is {r} AND density is {d}", (r, d))
                                              for r in rv.names for d in dv.names], description="rule")
        self.consequent = widgets.Dropdown(options=list(self.system.eta.names), description="THEN eta is")
        self.reset = widgets.Button(description="reset to Table I")
        self.readout = widgets.HTML()
        self.table = widgets.HTML()
        self.aggregation_out = widgets.Output()
        self.surface_out = widgets.Output()

        self._syncing = False
        self._show_rule()
        self.density.observe(lambda _: self.update_point(), names="value")
        self.risk.observe(lambda _: self.update_point(), names="value")
        self.rule.observe(lambda _: self._show_rule(), names="value")
        self.consequent.observe(lambda _: self._edit_rule(), names="value")
        self.reset.on_click(lambda _: self.set_system(self.original))
        self.widget = widgets.VBox([
            widgets.HBox([self.density, self.risk]),
            self.readout,
            self.aggregation_out,
            widgets.HBox([self.rule, self.consequent, self.reset]),
            widgets.HBox([self.table, self.surface_out]),
        ])
        self.update_point()
        self.update_surface()

    # -- reacting to the controls ---------------------------------------------
    def _show_rule(self) -> None:
        # Selecting a rule shows its current consequent without editing anything.
        self._syncing = True
        self.consequent.value = self.system.rules.get(self.rule.value, self.system.eta.names[0])
        self._syncing = False

    def _edit_rule(self) -> None:
        if not self._syncing:
            risk, density = self.rule.value
            self.set_system(self.system.with_rule(risk, density, self.consequent.value))

    def set_system(self, system: FuzzyCostLimit) -> None:
        """Replace the system (e.g. one edited with ``with_set``) and redraw everything."""
        self.system = system
        self._show_rule()
        self.update_point()
        self.update_surface()

    def update_point(self) -> float | None:
        """Recompute and redraw the aggregation for the slider values; return eta (None if no rule fires)."""
        rho, risk = self.density.value, self.risk.value
        try:
            self.eta = self.system.cost_limit(rho, risk)
        except ValueError as exc:  # an edited system may fire no rule here: say so, draw nothing
            self.eta = None
            self.readout.value = f"<span style='color:crimson'>{exc}</span>"
            self.aggregation_out.clear_output()
            return None
        s = self.system.firing_strengths(rho, risk)
        self.readout.value = (
            "firing strengths: " + ", ".join(f"{k} <b>{float(v):.3f}</b>" for k, v in s.items())
            + f" &rarr; <b>eta = {self.eta:.4f}</b>"
        )
        self._draw(self.aggregation_out, lambda: plot_aggregation(rho, risk, self.system))
        return self.eta

    def update_surface(self) -> None:
        """Redraw the rule table and the eta surface for the current system."""
        rv, dv = self.system.risk, self.system.density
        head = "".join(f"<th>{d}</th>" for d in dv.names)
        rows = []
        for r in rv.names:
            cells = []
            for d in dv.names:
                out = self.system.rules.get((r, d), "&mdash;")
                edited = out != self.original.rules.get((r, d), "&mdash;")
                cells.append(f"<td style='color:{'crimson' if edited else 'inherit'}'>{out}</td>")
            rows.append(f"<tr><th>{r}</th>{''.join(cells)}</tr>")
        self.table.value = f"<table><tr><th>risk \\ density</th>{head}</tr>{''.join(rows)}</table>"
        try:
            self._draw(self.surface_out, lambda: plot_surface(self.system, n=self.surface_n))
        except ValueError as exc:
            self.surface_out.clear_output()
            self.table.value += f"<p style='color:crimson'>surface: {exc}</p>"

    @staticmethod
    def _draw(out: widgets.Output, make_figure) -> None:
        with out:
            out.clear_output(wait=True)
            fig = make_figure()
            display(fig)
            plt.close(fig)


def fuzzy_panel(**kwargs) -> widgets.VBox:
    """Build a :class:`FuzzyPanel` and return its widget (keyword arguments go to the panel)."""
    return FuzzyPanel(**kwargs).widget
