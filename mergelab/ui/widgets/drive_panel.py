"""A human at the wheel: five buttons that step the merge one decision per click (ipywidgets).

A thin face over :class:`mergelab.sim.human_driver.DriveSession`: each button calls
:meth:`DrivePanel.press`, which steps the session and redraws the road plan.
The recorded trajectory is ``panel.session.trajectory()``.
"""

from __future__ import annotations

import io

import ipywidgets as widgets
import matplotlib.pyplot as plt
from IPython.display import display

from mergelab.core import actions as A
from mergelab.ui.plots import road as plots
from mergelab.sim.human_driver import DriveSession

BUTTONS = [("◀ left", A.LEFT), ("right ▶", A.RIGHT), ("▲ faster", A.FASTER), ("● idle", A.IDLE),
           ("▼ slower", A.SLOWER)]


class DrivePanel:
    """Buttons LEFT / RIGHT / FASTER / IDLE / SLOWER, a seed box, a reset button and the road."""

    def __init__(self, density="medium", seed: int = 0, session: DriveSession | None = None):
        self.session = session if session is not None else DriveSession(density=density)
        self.seed = widgets.IntText(value=seed, description="seed", layout={"width": "160px"})
        self.reset_button = widgets.Button(description="reset", button_style="warning")
        self.reset_button.on_click(lambda _: self.reset())
        self.buttons = []
        for label, action in BUTTONS:
            b = widgets.Button(description=label, layout={"width": "100px"})
            b.on_click(lambda _, a=action: self.press(a))
            self.buttons.append(b)
        self.status = widgets.HTML()
        self.image = widgets.Image(format="png")
        self.widget = widgets.VBox([widgets.HBox([self.seed, self.reset_button]), widgets.HBox(self.buttons),
                                    self.status, self.image])
        self.reset()

    def reset(self) -> None:
        self.session.reset(int(self.seed.value))
        self._draw("reset: drive the green car onto the main lane and to the goal")

    def press(self, action) -> dict:
        """What a button does: one decision, then redraw. Returns the step's info."""
        if self.session.done:
            self._draw("the episode is over: press reset")
            return self.session.info
        _, reward, terminated, truncated, info = self.session.step(action)
        end = " — success!" if info["success"] else (" — crash" if info["crashed"] else "")
        self._draw(f"t={info['time']:.1f} s  {A.ACTION_NAMES[A.as_index(action)]}  reward={reward:+.2f}  "
                   f"cost={info['cost']:.2f}{end if terminated or truncated else ''}")
        return info

    def _draw(self, message: str) -> None:
        self.status.value = f"<b>{message}</b>"
        ax = plots.draw_road(self.session.env)
        buf = io.BytesIO()
        ax.figure.savefig(buf, format="png", dpi=80)
        plt.close(ax.figure)
        self.image.value = buf.getvalue()

    def _ipython_display_(self):
        display(self.widget)
