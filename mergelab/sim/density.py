"""Traffic density rho: its presets, the one parser of a density, and the draw of an episode's rho.

The spacing of the main-line traffic is ``d = d_s + v_rear / rho`` (a time headway of ``1 / rho``
seconds; docs/modelling.md#scenario), so a larger rho is denser traffic. An episode's rho is drawn
from a preset or fixed:

==========  =================  ==========================================
preset      rho                note
==========  =================  ==========================================
``low``     U[0.5, 0.7)
``medium``  U[0.5, 1.0]        the paper's "medium": the whole range
``high``    U(0.8, 1.0]
==========  =================  ==========================================

numpy only, so that command-line checks can use it without starting the simulator.
"""

from __future__ import annotations

import numbers

import numpy as np

from mergelab.core.checks import check_integer

DENSITY_PRESETS = {"low": (0.5, 0.7), "medium": (0.5, 1.0), "high": (0.8, 1.0)}
"""Preset name -> the interval rho is drawn from (see the table above for which ends are open)."""
DENSITY_NAMES = tuple(DENSITY_PRESETS)
"""The presets' names, sparsest first: the one list a command, a widget or a study names them from."""
RHO_RANGE = (0.5, 1.0)
"""Every rho, fixed or drawn, lies in this interval."""
EXPECTED = f"one of {sorted(DENSITY_PRESETS)} or a number in [0.5, 1]"


def validate_rho(density) -> float:
    """``density`` as a float rho, if it is a number in :data:`RHO_RANGE` (NaN is not).

    Raises
    ------
    ValueError
        Naming the value and what was expected.
    """
    if isinstance(density, (bool, np.bool_)):
        raise ValueError(f"density={density!r}; expected {EXPECTED}")
    try:
        rho = float(density)
    except (TypeError, ValueError):
        raise ValueError(f"density={density!r}; expected {EXPECTED}") from None
    if not RHO_RANGE[0] <= rho <= RHO_RANGE[1]:  # also rejects NaN
        raise ValueError(f"density={density!r} is outside [0.5, 1]")
    return rho


def parse_density(value) -> str | float:
    """A preset name, or a rho in [0.5, 1]; the text of a number (``"0.75"``) is read as that number.

    Raises
    ------
    ValueError
        Naming the value and what was expected.
    """
    if isinstance(value, str):
        if value in DENSITY_PRESETS:
            return value
        try:
            value = float(value)
        except ValueError:
            raise ValueError(f"density={value!r}; expected {EXPECTED}") from None
    if not isinstance(value, numbers.Real):
        raise ValueError(f"density={value!r}; expected {EXPECTED}")
    return validate_rho(value)


def sample_density(density, rng: np.random.Generator) -> float:
    """rho of an episode: drawn from the preset ``density`` with ``rng``, or ``density`` itself if a number."""
    density = parse_density(density)
    if isinstance(density, str):
        lo, hi = DENSITY_PRESETS[density]
        if density == "high":  # U(0.8, 1.0]: reflect the half-open draw
            return float(hi - rng.uniform(0.0, hi - lo))
        return float(rng.uniform(lo, hi))
    return density


def mean_cost_limit(risk: float, density="medium", points: int = 501) -> float:
    """A user's cost limit averaged over the traffic a density preset draws: the mean of
    ``fuzzy.cost_limit(rho, risk)`` over ``points`` evenly spaced ``rho`` of the preset's interval (its
    draw is uniform; :data:`DENSITY_PRESETS`), or eta at a fixed ``rho``. This is the
    limit a user's policy is held to on average in an evaluation at that density.

    Raises
    ------
    ValueError
        If ``risk`` is not in [0, 100], ``density`` is not a preset or a rho in [0.5, 1], or ``points < 2``.
    """
    from mergelab.core import fuzzy
    from mergelab.core.eta import check_risk

    risk = check_risk(risk)
    points = check_integer("points", points, 2)
    density = parse_density(density)
    if isinstance(density, str):
        lo, hi = DENSITY_PRESETS[density]
        return float(fuzzy.cost_limit(np.linspace(lo, hi, int(points)), risk).mean())
    return float(fuzzy.cost_limit(float(density), risk))
