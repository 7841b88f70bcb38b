"""Tests for mergelab.core.fuzzy: the paper's worked example, the surface, a scikit-fuzzy oracle, bad inputs."""

from __future__ import annotations

import math
import timeit

import numpy as np
import pytest

from mergelab.core import fuzzy
from mergelab.core.fuzzy import FuzzyCostLimit, FuzzySet, LinguisticVariable, trap, tri


# --------------------------------------------------------------------------- membership functions
def test_trap_and_tri_values():
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    assert np.allclose(trap(x, 1, 2, 3, 4), [0, 0, 1, 1, 0, 0])
    assert np.allclose(trap(1.5, 1, 2, 3, 4), 0.5)
    assert np.allclose(tri(x, 1, 3, 5), [0, 0, 0.5, 1, 0.5, 0])


@pytest.mark.parametrize(
    "params, x, expected",
    [
        ((0.5, 0.5, 0.5, 0.7), [0.5, 0.6, 0.7, 0.8], [1.0, 0.5, 0.0, 0.0]),  # low density: vertical left edge
        ((0.8, 1.0, 1.0, 1.0), [0.8, 0.9, 1.0], [0.0, 0.5, 1.0]),  # high density: vertical right edge
        ((0, 0, 30, 50), [0, 30, 40, 50], [1.0, 1.0, 0.5, 0.0]),
        ((50, 70, 100, 100), [50, 60, 100], [0.0, 0.5, 1.0]),
        ((2, 2, 2, 2), [1.9, 2.0, 2.1], [0.0, 1.0, 0.0]),  # a spike
    ],
)
def test_degenerate_shoulders_have_membership_one(params, x, expected):
    with np.errstate(all="raise"):  # no division by zero anywhere
        assert np.allclose(trap(np.array(x), *params), expected)
        assert np.allclose([FuzzySet("s", "trap", params)._scalar(v) for v in x], expected)


def test_right_angled_triangles():
    assert tri(0.0, 0, 0, 0.06) == 1.0
    assert tri(0.1, 0.04, 0.1, 0.1) == 1.0
    assert np.isclose(tri(0.03, 0, 0, 0.06), 0.5)


def test_unordered_corners_raise():
    with pytest.raises(ValueError, match="a <= b <= c <= d"):
        trap(0.0, 1, 0, 2, 3)
    with pytest.raises(ValueError, match="non-decreasing"):
        FuzzySet("bad", "tri", (3, 2, 1))


# --------------------------------------------------------------------------- the paper's worked example
def test_worked_example_memberships():
    m = fuzzy.memberships(0.57, 45)
    assert m["risk"]["conservative"] == pytest.approx(0.25, abs=1e-12)
    assert m["risk"]["neutral"] == pytest.approx(0.8, abs=1e-12)
    assert m["risk"]["aggressive"] == 0.0
    assert m["density"]["low"] == pytest.approx(0.65, abs=1e-12)
    assert m["density"]["medium"] == pytest.approx(0.35, abs=1e-12)
    assert m["density"]["high"] == 0.0


def test_worked_example_strengths_and_eta():
    s = fuzzy.firing_strengths(0.57, 45)
    assert set(s) == {"small", "medium", "large"}
    assert abs(s["small"] - 0.25) < 1e-9
    assert abs(s["medium"] - 0.35) < 1e-9
    assert abs(s["large"] - 0.65) < 1e-9
    eta = fuzzy.cost_limit(0.57, 45)
    assert isinstance(eta, float)
    assert abs(eta - 0.0595) <= 2e-4
    assert abs(eta - 0.05949) < 1e-5


def test_aggregate_is_the_union_of_clipped_sets():
    u, mu = fuzzy.aggregate(0.57, 45)
    assert u.shape == mu.shape == (fuzzy.RESOLUTION,)
    assert u[0] == 0.0 and u[-1] == pytest.approx(0.1)
    assert mu.max() == pytest.approx(0.65)  # the large set, clipped at 0.65, on top
    assert mu[0] == pytest.approx(0.25)  # small, clipped at 0.25, at eta = 0
    expected = np.maximum.reduce([np.minimum(tri(u, 0, 0, 0.06), 0.25),
                                  np.minimum(tri(u, 0.01, 0.05, 0.09), 0.35),
                                  np.minimum(tri(u, 0.04, 0.1, 0.1), 0.65)])
    assert np.allclose(mu, expected)
    centroid = np.trapezoid(u * mu, u) / np.trapezoid(mu, u)
    assert fuzzy.cost_limit(0.57, 45) == pytest.approx(centroid, abs=1e-12)


def test_resolution_is_a_parameter_and_converges():
    coarse = FuzzyCostLimit(resolution=101).cost_limit(0.57, 45)
    fine = FuzzyCostLimit(resolution=20001).cost_limit(0.57, 45)
    assert abs(fine - 0.05949) < 1e-5
    assert abs(coarse - fine) < 1e-4
    with pytest.raises(ValueError, match="resolution"):
        FuzzyCostLimit(resolution=2)


# --------------------------------------------------------------------------- the surface
def test_surface_50x50_bounds_and_extremes():
    rho = np.linspace(0.5, 1.0, 50)
    risk = np.linspace(0.0, 100.0, 50)
    eta = fuzzy.cost_limit(rho[:, None], risk[None, :])
    assert eta.shape == (50, 50)
    assert np.all((eta >= 0.0) & (eta <= 0.1))
    # The extremes sit where the corner rules fire fully ...
    assert np.allclose(eta[np.ix_(rho == 1.0, risk <= 30)], eta.min(), atol=1e-12)
    assert np.allclose(eta[np.ix_(rho == 0.5, risk >= 70)], eta.max(), atol=1e-12)
    # ... and, cell by cell of Table I, cells whose rule says small < medium < large on average.
    risk_cells = {"conservative": risk < 100 / 3, "neutral": (risk >= 100 / 3) & (risk < 200 / 3), "aggressive": risk >= 200 / 3}
    rho_cells = {"low": rho < 2 / 3, "medium": (rho >= 2 / 3) & (rho < 5 / 6), "high": rho >= 5 / 6}
    means = {(r, d): eta[np.ix_(dm, rm)].mean() for r, rm in risk_cells.items() for d, dm in rho_cells.items()}
    by_output = {o: [m for k, m in means.items() if fuzzy.TABLE_I[k] == o] for o in ("small", "medium", "large")}
    assert max(by_output["small"]) < min(by_output["medium"]) and max(by_output["medium"]) < min(by_output["large"])
    assert means[("conservative", "high")] < min(by_output["medium"])
    assert means[("aggressive", "low")] > max(by_output["medium"])
    assert means[("aggressive", "low")] - means[("conservative", "high")] > 0.04


def test_vectorised_matches_scalar_and_broadcasts():
    rho = np.array([0.5, 0.57, 0.66, 0.83, 1.0])
    risk = np.array([0.0, 45.0, 50.0, 71.0, 100.0])
    vec = fuzzy.cost_limit(rho, risk)
    assert vec.shape == (5,)
    assert np.allclose(vec, [fuzzy.cost_limit(float(a), float(b)) for a, b in zip(rho, risk)], atol=1e-15)
    assert fuzzy.cost_limit(rho[:, None], 45).shape == (5, 1)
    s = fuzzy.firing_strengths(rho[:, None], risk[None, :])
    assert s["small"].shape == (5, 5)
    # chunked evaluation (more inputs than CHUNK) gives the same numbers
    big_rho = np.linspace(0.5, 1.0, fuzzy.CHUNK + 7)
    big = fuzzy.cost_limit(big_rho, 45.0)
    assert np.allclose(big[[0, -1]], [fuzzy.cost_limit(0.5, 45.0), fuzzy.cost_limit(1.0, 45.0)])


def test_monotonicity_violations_are_small_and_where_expected():
    rho, risk, eta = fuzzy.surface(51, 51)
    v = fuzzy.monotonicity_violations(rho, risk, eta)
    assert len(v["density_up"]) > 0 and len(v["risk_down"]) > 0  # not strictly monotone
    # ... but the trend holds end to end, and the wiggles are small (< 2 % of the universe per grid step).
    assert np.all(eta[0, :] > eta[-1, :]) and np.all(eta[:, -1] > eta[:, 0])
    assert np.diff(eta, axis=0).max() < 2e-3 and np.diff(eta, axis=1).min() > -2e-3
    assert np.all((v["density_up"][:, 0] > 0.6) & (v["density_up"][:, 0] < 0.9))
    assert np.all((v["risk_down"][:, 1] > 35) & (v["risk_down"][:, 1] < 65))


def test_scalar_call_is_fast():
    fuzzy.cost_limit(0.57, 45)
    per_call = min(timeit.repeat(lambda: fuzzy.cost_limit(0.57, 45), number=200, repeat=5)) / 200
    assert per_call < 1e-3  # ~15 us on a laptop core; generous for a shared CI box


# --------------------------------------------------------------------------- scikit-fuzzy oracle
def _skfuzzy_oracle(system: FuzzyCostLimit):
    skfuzzy = pytest.importorskip("skfuzzy")
    from skfuzzy import control as ctrl

    # Input grids contain every corner, so skfuzzy's interpolated memberships are exact.
    risk = ctrl.Antecedent(np.linspace(0, 100, 1001), "risk")
    density = ctrl.Antecedent(np.linspace(0.5, 1.0, 501), "density")
    eta = ctrl.Consequent(np.linspace(0.0, 0.1, system.resolution), "eta", defuzzify_method="centroid")
    for var, lv in ((risk, system.risk), (density, system.density), (eta, system.eta)):
        for s in lv.sets:
            mf = skfuzzy.trimf if s.shape == "tri" else skfuzzy.trapmf
            var[s.name] = mf(var.universe, list(s.params))
    rules = [ctrl.Rule(risk[r] & density[d], eta[o]) for (r, d), o in system.rules.items()]
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))

    def evaluate(rho: float, r: float) -> float:
        sim.input["risk"] = r
        sim.input["density"] = rho
        sim.compute()
        return float(sim.output["eta"])

    return evaluate


def test_agrees_with_scikit_fuzzy_on_a_grid():
    oracle = _skfuzzy_oracle(fuzzy.DEFAULT)
    rho = np.linspace(0.5, 1.0, 16)
    risk = np.linspace(0.0, 100.0, 16)
    ours = fuzzy.cost_limit(rho[:, None], risk[None, :])
    theirs = np.array([[oracle(a, b) for b in risk] for a in rho])
    assert np.abs(ours - theirs).max() < 1e-3
    assert oracle(0.57, 45) == pytest.approx(fuzzy.cost_limit(0.57, 45), abs=1e-3)


def test_agrees_with_scikit_fuzzy_after_edits():
    system = fuzzy.DEFAULT.with_rule("aggressive", "low", "small").with_set("eta", "small", "tri", (0, 0, 0.03))
    oracle = _skfuzzy_oracle(system)
    pts = [(0.55, 90.0), (0.57, 45.0), (0.95, 10.0), (0.75, 60.0)]
    for rho, r in pts:
        assert abs(system.cost_limit(rho, r) - oracle(rho, r)) < 1e-3


# --------------------------------------------------------------------------- editing and validation of the system
def test_with_rule_changes_the_answer_and_leaves_the_original():
    edited = fuzzy.DEFAULT.with_rule("aggressive", "low", "small")
    assert edited.rules[("aggressive", "low")] == "small"
    assert fuzzy.DEFAULT.rules[("aggressive", "low")] == "large"
    assert edited.cost_limit(0.5, 100) < 0.03 < fuzzy.cost_limit(0.5, 100)
    with pytest.raises(TypeError):
        fuzzy.DEFAULT.rules[("aggressive", "low")] = "small"  # read-only: edits go through with_rule


def test_unknown_names_and_bad_sets_are_rejected():
    with pytest.raises(ValueError, match="no set 'reckless'"):
        fuzzy.DEFAULT.with_rule("reckless", "low", "large")
    with pytest.raises(ValueError, match="no set 'huge'"):
        fuzzy.DEFAULT.with_rule("neutral", "low", "huge")
    with pytest.raises(ValueError, match="leave the universe"):
        fuzzy.DEFAULT.with_set("eta", "large", "tri", (0.04, 0.1, 0.2))
    with pytest.raises(ValueError, match="needs 4 corners"):
        fuzzy.DEFAULT.with_set("density", "low", "trap", (0.5, 0.6, 0.7))
    with pytest.raises(ValueError, match="variable must be"):
        fuzzy.DEFAULT.with_set("speed", "low", "tri", (0, 1, 2))
    with pytest.raises(ValueError, match="distinct names"):
        LinguisticVariable("x", 0, 1, (FuzzySet("a", "tri", (0, 0, 1)), FuzzySet("a", "tri", (0, 1, 1))))
    with pytest.raises(ValueError, match="at least one"):
        FuzzyCostLimit(rules={})


def test_no_rule_fires_raises_not_nan():
    partial = FuzzyCostLimit(rules={("aggressive", "low"): "large"})
    assert partial.cost_limit(0.5, 100) == pytest.approx(fuzzy.cost_limit(0.5, 100))
    with pytest.raises(ValueError, match="no rule fires for density=0.9, risk=10"):
        partial.cost_limit(0.9, 10)
    with pytest.raises(ValueError, match="no rule fires"):
        partial.cost_limit(np.array([0.5, 0.9]), np.array([100, 10]))


# --------------------------------------------------------------------------- bad inputs
BAD = [
    ("risk", 0.57, -1, "-1"),
    ("risk", 0.57, 100.5, "100.5"),
    ("risk", 0.57, math.nan, "nan"),
    ("risk", 0.57, "45", "'45'"),
    ("risk", 0.57, None, "None"),
    ("risk", 0.57, True, "True"),
    ("density", 0.49, 45, "0.49"),
    ("density", 1.01, 45, "1.01"),
    ("density", math.nan, 45, "nan"),
    ("density", "dense", 45, "'dense'"),
    ("density", [0.6, 1.2], 45, "1.2"),
    ("risk", 0.6, np.array([10, np.inf]), "inf"),
    ("risk", 0.6, np.array(["a"]), "a"),
]


@pytest.mark.parametrize("name, density, risk, shown", BAD)
@pytest.mark.parametrize("func", [fuzzy.cost_limit, fuzzy.firing_strengths, fuzzy.aggregate, fuzzy.memberships])
def test_bad_inputs_raise_naming_input_value_and_range(func, name, density, risk, shown):
    universe = "[0, 100]" if name == "risk" else "[0.5, 1]"
    with pytest.raises(ValueError) as err:
        func(density, risk)
    msg = str(err.value)
    assert msg.startswith(name) and universe in msg and shown in msg
