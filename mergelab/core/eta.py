"""The cost limit of an episode: one rule from (risk preference, traffic density) to eta.

A user states a risk preference (paper §III-C); the fuzzy module turns it and the
episode's traffic density rho into the cost limit ``eta = cost_limit(rho, risk)``.
Alternatively eta is fixed outright (the paper's eta-sensitivity study). Every
part of mergelab that needs the eta of an episode (training, evaluation, the
observation of a risk-conditioned policy) asks a :class:`CostLimitRule`, so
there is one way from a user to a number (:func:`mergelab.sim.density.mean_cost_limit` averages a
user's limit over the traffic of a density preset). Beyond the paper, :func:`risk_lookahead` gives the
same user a look-ahead for the paper's shield.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mergelab.core import fuzzy
from mergelab.core.checks import check_number

DEFAULT_RISK = 50.0
"""Risk preference [%] of a neutral user, used when neither a fixed eta nor a risk is given."""


def check_risk(risk) -> float:
    """``risk`` as a float, if it is a finite number in the risk universe [0, 100] %.

    Raises
    ------
    ValueError
        Naming the value and the range.
    """
    lo, hi = fuzzy.RISK.low, fuzzy.RISK.high
    return check_number("risk", risk, lo, hi, expected=f"a number in [{lo:g}, {hi:g}] (percent)")


def check_eta(eta) -> float:
    """``eta`` as a float, if it is a finite number >= 0.

    Raises
    ------
    ValueError
        Naming the value and what was expected.
    """
    return check_number("cost_limit", eta, 0)


@dataclass(frozen=True)
class CostLimitRule:
    """How an episode's eta is chosen: a fixed ``cost_limit``, or the fuzzy limit of ``risk``.

    Give at most one of them; with neither, the user is neutral (:data:`DEFAULT_RISK`).
    """

    cost_limit: float | None = None
    risk: float | None = None

    def __post_init__(self) -> None:
        if self.cost_limit is not None and self.risk is not None:
            raise ValueError(f"cost_limit={self.cost_limit!r} and risk={self.risk!r}: give one of them, not both")
        if self.cost_limit is not None:
            object.__setattr__(self, "cost_limit", check_eta(self.cost_limit))
        else:
            object.__setattr__(self, "risk", check_risk(DEFAULT_RISK if self.risk is None else self.risk))

    def eta(self, rho: float) -> float:
        """The cost limit of an episode of density ``rho``."""
        if self.cost_limit is not None:
            return self.cost_limit
        return float(fuzzy.cost_limit(rho, self.risk))

    def describe(self) -> dict:
        """The rule as plain data (for ``config.json`` and policy files)."""
        if self.cost_limit is not None:
            return {"rule": "fixed", "eta": self.cost_limit}
        return {"rule": "fuzzy", "risk": self.risk, "density": "each episode's rho",
                "function": "mergelab.core.fuzzy.cost_limit(rho, risk)"}


def risk_lookahead(risk: float) -> int:
    """The paper's shield's look-ahead for a user's risk preference [%], beyond the paper: its ``sigma`` in
    decision steps of 0.1 s, ``10 - risk / 10`` rounded half up and clipped to 1..10 (9 steps at 10 %, the
    paper's 5 at 50 %, 1 step at 90 %). Give it to the environment as ``shield_sigma``
    (:class:`mergelab.sim.shield.ShieldWrapper`); the cost ``c_r`` keeps the environment's ``sigma``.
    docs/results.md (the risk dial beyond the paper) reads what training behind it did.

    Raises
    ------
    ValueError
        If ``risk`` is not a finite number in [0, 100].
    """
    return int(min(10, max(1, math.floor(10.5 - check_risk(risk) / 10.0))))
