"""Human-aligned cost limits: Mamdani fuzzy inference (paper §III-C, Table I; docs/modelling.md#fuzzy-cost-limit).

The CMDP cost limit ``eta`` is computed from the user's risk preference (in
percent) and the traffic density by the four steps of Mamdani inference:

1. **Fuzzification** -- each crisp input gets a membership degree in every
   fuzzy set of its linguistic variable (``tri`` and ``trap`` below).
2. **Rule evaluation** -- each rule "IF risk is A AND density is B THEN eta is
   C" fires with strength ``min(mu_A(risk), mu_B(density))``; an output set's
   strength is the ``max`` over the rules that name it.
3. **Aggregation** -- every output set is clipped at its strength (min
   implication) and the clipped sets are unioned (max) on the output universe.
4. **Defuzzification** -- ``eta`` is the centroid of the union,
   ``int u mu(u) du / int mu(u) du``, integrated with the trapezoid rule on a
   uniform grid of ``resolution`` points over [0, 0.1].

Everything here is numpy and works on scalars and arrays alike. The sets
(:mod:`mergelab.core.fuzzy_sets`, step 1) and
the rule table are data (:data:`RISK`, :data:`DENSITY`, :data:`ETA`,
:data:`TABLE_I`); a :class:`FuzzyCostLimit` bundles them, validates them, and
can be edited with :meth:`FuzzyCostLimit.with_rule` and
:meth:`FuzzyCostLimit.with_set`. The module-level functions use
:data:`DEFAULT`, the paper's system.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from mergelab.core.checks import check_integer, is_number
from mergelab.core.fuzzy_sets import FuzzySet, LinguisticVariable, trap, tri

__all__ = [
    "tri",
    "trap",
    "FuzzySet",
    "LinguisticVariable",
    "FuzzyCostLimit",
    "RISK",
    "DENSITY",
    "ETA",
    "TABLE_I",
    "DEFAULT",
    "default_cost_limit",
    "memberships",
    "firing_strengths",
    "aggregate",
    "cost_limit",
    "surface",
    "monotonicity_violations",
]


# --------------------------------------------------------------------------- #
# 2. The paper's system (docs/modelling.md#fuzzy-cost-limit)
# --------------------------------------------------------------------------- #
RISK = LinguisticVariable(
    "risk",
    0.0,
    100.0,
    (
        FuzzySet("conservative", "trap", (0, 0, 30, 50)),
        FuzzySet("neutral", "tri", (25, 50, 75)),
        FuzzySet("aggressive", "trap", (50, 70, 100, 100)),
    ),
    unit=" (percent)",
)
"""Risk preference in percent."""

DENSITY = LinguisticVariable(
    "density",
    0.5,
    1.0,
    (
        FuzzySet("low", "trap", (0.5, 0.5, 0.5, 0.7)),
        FuzzySet("medium", "trap", (0.5, 0.7, 0.8, 1.0)),
        FuzzySet("high", "trap", (0.8, 1.0, 1.0, 1.0)),
    ),
)
"""Traffic density rho."""

ETA = LinguisticVariable(
    "eta",
    0.0,
    0.1,
    (
        FuzzySet("small", "tri", (0, 0, 0.06)),
        FuzzySet("medium", "tri", (0.01, 0.05, 0.09)),
        FuzzySet("large", "tri", (0.04, 0.1, 0.1)),
    ),
)
"""The cost limit (output)."""

TABLE_I: Mapping[tuple[str, str], str] = MappingProxyType(
    {
        ("conservative", "high"): "small",
        ("conservative", "medium"): "small",
        ("conservative", "low"): "medium",
        ("neutral", "high"): "small",
        ("neutral", "medium"): "medium",
        ("neutral", "low"): "large",
        ("aggressive", "high"): "medium",
        ("aggressive", "medium"): "large",
        ("aggressive", "low"): "large",
    }
)
"""Paper Table I: ``(risk set, density set) -> eta set``. The paper's prose says
"low density and aggressive gives small"; the table and the worked example say
large, and mergelab follows the table."""

RESOLUTION = 1001
"""Default number of grid points on the output universe (spacing 1e-4 on [0, 0.1])."""

CHUNK = 4096
"""Inputs per block when aggregating arrays, so memory stays ``CHUNK * resolution`` floats."""


# --------------------------------------------------------------------------- #
# 3. The inference system
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class FuzzyCostLimit:
    """A Mamdani system mapping (density, risk) to the cost limit eta.

    Frozen: edit it with :meth:`with_rule`, :meth:`with_set` or
    :func:`dataclasses.replace`, which return a new, validated system.

    Attributes
    ----------
    risk : LinguisticVariable
        Input 1, risk preference in percent (default :data:`RISK`).
    density : LinguisticVariable
        Input 2, traffic density (default :data:`DENSITY`).
    eta : LinguisticVariable
        Output, the cost limit (default :data:`ETA`).
    rules : Mapping[(str, str), str]
        ``(risk set, density set) -> eta set`` (default :data:`TABLE_I`). A
        partial table is allowed; inputs that fire no rule then raise.
    resolution : int
        Grid points on the output universe for aggregation and the centroid
        (default 1001, i.e. spacing 1e-4 on [0, 0.1]).
    """

    risk: LinguisticVariable = RISK
    density: LinguisticVariable = DENSITY
    eta: LinguisticVariable = ETA
    rules: Mapping[tuple[str, str], str] = field(default_factory=lambda: TABLE_I)
    resolution: int = RESOLUTION

    def __post_init__(self) -> None:
        check_integer("resolution", self.resolution, 3)
        rules = dict(self.rules)
        if not rules:
            raise ValueError("rules must name at least one (risk, density) -> eta rule; got none")
        for key, out in rules.items():
            if not (isinstance(key, tuple) and len(key) == 2):
                raise ValueError(f"rule key must be a (risk set, density set) pair; got {key!r}")
            self.risk.index(key[0]), self.density.index(key[1]), self.eta.index(out)
        object.__setattr__(self, "rules", MappingProxyType(rules))
        # Precomputed once: rule indices, the output grid, each output set on it,
        # and the trapezoid weights, so a call is a few small array operations.
        keys = list(rules)
        ri = np.array([self.risk.index(r) for r, _ in keys])
        di = np.array([self.density.index(d) for _, d in keys])
        oi = np.array([self.eta.index(rules[k]) for k in keys])
        grid = np.linspace(self.eta.low, self.eta.high, int(self.resolution))
        weights = np.full(grid.shape, grid[1] - grid[0])
        weights[[0, -1]] *= 0.5
        out_mu = self.eta.memberships(grid).T  # (n_out, resolution)
        if (out_mu.max(axis=1) <= 0).any():
            empty = [n for n, m in zip(self.eta.names, out_mu.max(axis=1)) if m <= 0]
            raise ValueError(f"eta sets {empty} are empty on a {self.resolution}-point grid; raise resolution")
        cache = dict(
            ri=ri,
            di=di,
            mask=oi[None, :] == np.arange(len(self.eta.sets))[:, None],  # (n_out, n_rules)
            grid=grid,
            out_mu=out_mu,
            w=weights,
            wu=weights * grid,
            scalar_rules=[(self.risk.index(r), self.density.index(d), self.eta.index(o)) for (r, d), o in rules.items()],
        )
        object.__setattr__(self, "_cache", cache)

    # -- editing -------------------------------------------------------------
    def with_rule(self, risk: str, density: str, eta: str | None) -> "FuzzyCostLimit":
        """A copy with the rule for ``(risk, density)`` set to ``eta`` (``None`` removes it)."""
        rules = dict(self.rules)
        if eta is None:
            rules.pop((risk, density), None)
        else:
            rules[(risk, density)] = eta
        return replace(self, rules=rules)

    def with_set(self, variable: str, name: str, shape: str, params) -> "FuzzyCostLimit":
        """A copy in which set ``name`` of ``variable`` ("risk", "density", "eta") has new corners."""
        if variable not in ("risk", "density", "eta"):
            raise ValueError(f"variable must be 'risk', 'density' or 'eta'; got {variable!r}")
        var: LinguisticVariable = getattr(self, variable)
        i = var.index(name)
        sets = list(var.sets)
        sets[i] = FuzzySet(name, shape, tuple(params))
        return replace(self, **{variable: replace(var, sets=tuple(sets))})

    @property
    def universe(self) -> np.ndarray:
        """The output grid on which sets are aggregated (read-only copy)."""
        return self._cache["grid"].copy()

    # -- the four steps --------------------------------------------------------
    def memberships(self, density, risk) -> dict[str, dict[str, np.ndarray]]:
        """Step 1: ``{"risk": {set: mu}, "density": {set: mu}}`` for validated inputs."""
        rho = self.density.check(density)
        r = self.risk.check(risk)
        return {
            "risk": {s.name: s(r) for s in self.risk.sets},
            "density": {s.name: s(rho) for s in self.density.sets},
        }

    def _strengths(self, rho: np.ndarray, r: np.ndarray) -> np.ndarray:
        # Step 2 on validated arrays: (..., n_out).
        c = self._cache
        mu_r = self.risk.memberships(r)[..., c["ri"]]
        mu_d = self.density.memberships(rho)[..., c["di"]]
        w = np.minimum(mu_r, mu_d)  # (..., n_rules), AND = min
        return np.where(c["mask"], w[..., None, :], 0.0).max(axis=-1)  # OR over rules = max

    def firing_strengths(self, density, risk) -> dict[str, np.ndarray]:
        """Step 2: the strength of each output set, ``max`` over its rules of ``min`` of the antecedents.

        Parameters
        ----------
        density : float or array_like
            Traffic density in [0.5, 1].
        risk : float or array_like
            Risk preference in percent, [0, 100]. Broadcast against ``density``.

        Returns
        -------
        dict
            ``{eta set name: strength}``, arrays of the broadcast input shape.
        """
        rho, r = np.broadcast_arrays(self.density.check(density), self.risk.check(risk))
        s = self._strengths(rho, r)
        return {name: s[..., k] for k, name in enumerate(self.eta.names)}

    def aggregate(self, density, risk) -> tuple[np.ndarray, np.ndarray]:
        """Step 3: the union of the clipped output sets on the output grid.

        Returns
        -------
        universe : numpy.ndarray
            The ``resolution`` grid points on the eta universe.
        mu : numpy.ndarray
            Aggregated membership, shape ``broadcast(density, risk).shape + (resolution,)``.
        """
        rho, r = np.broadcast_arrays(self.density.check(density), self.risk.check(risk))
        s = self._strengths(rho, r)
        return self.universe, self._union(s)

    def _union(self, s: np.ndarray) -> np.ndarray:
        # Clip each set at its strength (min implication), then union (max).
        # A loop over the few output sets beats a strided max-reduction ~20x.
        out_mu = self._cache["out_mu"]
        mu = np.minimum(out_mu[0], s[..., 0, None])
        for k in range(1, len(out_mu)):
            np.maximum(mu, np.minimum(out_mu[k], s[..., k, None]), out=mu)
        return mu

    def cost_limit(self, density, risk):
        """Steps 1-4: eta, the centroid of the aggregated output set.

        Parameters
        ----------
        density : float or array_like
            Traffic density in [0.5, 1].
        risk : float or array_like
            Risk preference in percent, [0, 100].

        Returns
        -------
        float or numpy.ndarray
            eta in the output universe; a float for two scalar inputs.

        Raises
        ------
        ValueError
            For inputs outside their universes, NaN or non-numbers, and for
            inputs that fire no rule (an edited system may leave gaps).
        """
        if is_number(density) and is_number(risk):
            return self._cost_limit_scalar(density, risk)
        rho, r = np.broadcast_arrays(self.density.check(density), self.risk.check(risk))
        flat_rho, flat_r = rho.ravel(), r.ravel()
        out = np.empty(flat_rho.shape)
        c = self._cache
        for start in range(0, flat_rho.size, CHUNK):
            sl = slice(start, start + CHUNK)
            mu = self._union(self._strengths(flat_rho[sl], flat_r[sl]))
            area = mu @ c["w"]
            if (area <= 0).any():
                k = int(np.argmax(area <= 0))
                self._no_rule(flat_rho[sl][k], flat_r[sl][k])
            out[sl] = (mu @ c["wu"]) / area
        return out.reshape(rho.shape)

    def _cost_limit_scalar(self, density, risk) -> float:
        # Steps 1-2 for one (density, risk) in plain Python, then the shared steps 3-4 (_union and
        # the centroid). Why a second step 2: through the array path a single call costs about 5x
        # as much (numpy's per-call overhead on 1-element arrays), and training asks once per episode.
        rho = self.density.check_scalar(density)
        r = self.risk.check_scalar(risk)
        c = self._cache
        mu_r = [s._scalar(r) for s in self.risk.sets]
        mu_d = [s._scalar(rho) for s in self.density.sets]
        strengths = [0.0] * len(self.eta.sets)
        for i, j, o in c["scalar_rules"]:
            w = mu_r[i] if mu_r[i] < mu_d[j] else mu_d[j]
            if w > strengths[o]:
                strengths[o] = w
        mu = self._union(np.asarray(strengths))
        area = float(mu @ c["w"])
        if area <= 0:
            self._no_rule(rho, r)
        return float(mu @ c["wu"]) / area

    def _no_rule(self, rho: float, r: float) -> None:
        raise ValueError(
            f"no rule fires for density={float(rho):g}, risk={float(r):g}: every rule has strength 0 there, "
            f"so the aggregated set is empty and its centroid undefined; add a rule or widen a set "
            f"(rules: {dict(self.rules)})"
        )


def default_cost_limit(resolution: int = RESOLUTION) -> FuzzyCostLimit:
    """The paper's system (the sets of docs/modelling.md#fuzzy-cost-limit, Table I rules) on a ``resolution``-point output grid."""
    return FuzzyCostLimit(resolution=resolution)


DEFAULT = default_cost_limit()
"""The paper's system; the module-level functions below use it."""


def memberships(density, risk) -> dict[str, dict[str, np.ndarray]]:
    """Step 1 with :data:`DEFAULT`; see :meth:`FuzzyCostLimit.memberships`."""
    return DEFAULT.memberships(density, risk)


def firing_strengths(density, risk) -> dict[str, np.ndarray]:
    """Step 2 with :data:`DEFAULT`; see :meth:`FuzzyCostLimit.firing_strengths`."""
    return DEFAULT.firing_strengths(density, risk)


def aggregate(density, risk) -> tuple[np.ndarray, np.ndarray]:
    """Step 3 with :data:`DEFAULT`; see :meth:`FuzzyCostLimit.aggregate`."""
    return DEFAULT.aggregate(density, risk)


def cost_limit(density, risk):
    """eta for traffic density ``density`` in [0.5, 1] and risk preference ``risk`` in [0, 100] %.

    Uses :data:`DEFAULT`; see :meth:`FuzzyCostLimit.cost_limit`. The paper's
    worked example: ``cost_limit(0.57, 45)`` is 0.0595.
    """
    return DEFAULT.cost_limit(density, risk)


# --------------------------------------------------------------------------- #
# 4. The surface and where it is not monotone
# --------------------------------------------------------------------------- #
def surface(
    n_density: int = 101, n_risk: int = 101, system: FuzzyCostLimit | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """eta on a regular grid of the input universes.

    Returns
    -------
    density : numpy.ndarray, shape (n_density,)
    risk : numpy.ndarray, shape (n_risk,)
    eta : numpy.ndarray, shape (n_density, n_risk)
    """
    system = system or DEFAULT
    rho = np.linspace(system.density.low, system.density.high, n_density)
    r = np.linspace(system.risk.low, system.risk.high, n_risk)
    return rho, r, system.cost_limit(rho[:, None], r[None, :])


def monotonicity_violations(
    density: np.ndarray, risk: np.ndarray, eta: np.ndarray, tol: float = 1e-9
) -> dict[str, np.ndarray]:
    """Where a surface breaks the intended ordering.

    One expects eta to fall as density rises (denser traffic, less cost
    allowed) and to rise with risk appetite. Mamdani-centroid output need not
    be strictly monotone: as one clipped set grows, the union's centroid can
    move back before the next set takes over.

    Parameters
    ----------
    density, risk : numpy.ndarray
        The grid axes, as returned by :func:`surface`.
    eta : numpy.ndarray, shape (len(density), len(risk))
        The surface.
    tol : float
        Steps smaller than this count as flat.

    Returns
    -------
    dict
        ``"density_up"``: (density, risk) midpoints where eta *rises* with
        density by more than ``tol``; ``"risk_down"``: midpoints where eta
        *falls* as risk rises. Arrays of shape (k, 2).
    """
    d_rho = np.diff(eta, axis=0)
    d_risk = np.diff(eta, axis=1)
    i, j = np.nonzero(d_rho > tol)
    up = np.column_stack([(density[i] + density[i + 1]) / 2, risk[j]])
    i, j = np.nonzero(d_risk < -tol)
    down = np.column_stack([density[i], (risk[j] + risk[j + 1]) / 2])
    return {"density_up": up, "risk_down": down}
