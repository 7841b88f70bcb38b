"""The methods of the paper's comparison and ablation as named presets of one SACD (docs/modelling.md#methods).

Every SACD variant is the same code with three switches: the constraint (cost
critic + Lagrange multiplier, or learning from reward - cost), the shield and its
predictor, and the n of the n-step targets.

=================  ==================  ===========  =========  ===
name               label               constrained  shield     n
=================  ==================  ===========  =========  ===
``sacd``           SACD                no           none       1
``sacd-lag``       SACD-λ              yes          none       1
``sacd-lag-m``     SACD-λ-M            yes          mpc        1
``sacd-lag-tm``    SACD-λ-TM           yes          mpc        3
``sacd-lag-simple`` SACD-λ-Simple      yes          simple     3
=================  ==================  ===========  =========  ===

SACD-λ-TM is the paper's method. SACD-λ-Simple uses n = 3: the paper sets it
beside SACD-λ-TM to isolate the predictor ("the effects of MPC in the ASM"), so
only the predictor differs between the two.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from mergelab.sim.shield_names import PREDICTORS

if TYPE_CHECKING:  # imported when a config is made, so that naming the presets does not load torch
    from mergelab.agents.sacd_config import SACDConfig


@dataclass(frozen=True)
class Preset:
    """One method of docs/modelling.md#methods.

    Attributes
    ----------
    name : str
        The command-line name (``mergelab train --algo NAME``).
    label : str
        The name in tables and plots (the paper's).
    constrained : bool
        Cost critic + Lagrange multiplier (True) or reward - cost (False).
    shield : str or None
        ``None`` (no shield) or one of :data:`~mergelab.sim.shield_names.PREDICTORS`: the shield's predictor.
    n_step : int
        n of the n-step targets.
    description : str
        One line for ``--help`` and lessons.
    """

    name: str
    label: str
    constrained: bool
    shield: str | None
    n_step: int
    description: str

    def __post_init__(self) -> None:
        if self.shield is not None and self.shield not in PREDICTORS:
            raise ValueError(f"shield={self.shield!r}; expected None or one of {list(PREDICTORS)}")

    def sacd_config(self, **overrides) -> "SACDConfig":
        """An :class:`SACDConfig` for this method; ``overrides`` set other fields (e.g. ``batch_size``).

        Raises
        ------
        ValueError
            If an override contradicts the preset (``constrained`` or ``n_step``).
        """
        for key in ("constrained", "n_step"):
            if key in overrides and overrides[key] != getattr(self, key):
                raise ValueError(
                    f"{key}={overrides[key]!r} contradicts preset {self.name!r} ({key}={getattr(self, key)!r})"
                )
        from mergelab.agents.sacd_config import SACDConfig

        overrides = {k: v for k, v in overrides.items() if k not in ("constrained", "n_step")}
        return SACDConfig(constrained=self.constrained, n_step=self.n_step, **overrides)


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("sacd", "SACD", False, None, 1, "SAC-Discrete on reward - cost, no constraint, no shield"),
        Preset("sacd-lag", "SACD-λ", True, None, 1, "Lagrangian SACD (cost critic + multiplier), no shield"),
        Preset("sacd-lag-m", "SACD-λ-M", True, "mpc", 1, "Lagrangian SACD with the MPC-predictor shield, n = 1"),
        Preset("sacd-lag-tm", "SACD-λ-TM", True, "mpc", 3,
               "the paper's method: Lagrangian SACD, MPC-predictor shield, 3-step targets"),
        Preset("sacd-lag-simple", "SACD-λ-Simple", True, "simple", 3,
               "SACD-λ-TM with the simple (constant-velocity) predictor in the shield"),
    )
}


def preset_names() -> list[str]:
    """The known preset names, in the order of the paper's tables."""
    return list(PRESETS)


def get_preset(name: str) -> Preset:
    """The preset called ``name``.

    Raises
    ------
    ValueError
        If ``name`` is unknown; the message lists the known names.
    """
    try:
        return PRESETS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown method {name!r}; expected one of {', '.join(PRESETS)}") from None
