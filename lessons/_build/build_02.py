"""Write lessons/02_fuzzy_cost_limits.ipynb (without outputs).

Run from the repository root:  .venv/bin/python lessons/_build/build_02.py
The notebook is generated so that it can be regenerated after edits; change
this script, not the notebook.
"""

from __future__ import annotations

from pathlib import Path

import nbtools

OUT = Path(__file__).resolve().parents[1] / "02_fuzzy_cost_limits.ipynb"

md, code, write = nbtools.builder()
cells = md.cells


md(r"""
# Lesson 02: Human-aligned cost limits by fuzzy inference

**After this lesson you can**
- explain why the CMDP cost limit $\eta$ should depend on the person and on the traffic;
- run the four steps of Mamdani inference (fuzzification, rule evaluation, aggregation,
  centroid defuzzification) by hand and in a few lines of numpy;
- use `mergelab.core.fuzzy` to compute $\eta$ for any risk preference and traffic density, and edit its
  sets and rules;
- read the surface $\eta(\rho, \text{risk})$, including where it is *not* monotone and why.

**Where this sits in the paper:** §III-C "Human-aligned Safety Cost Limits", Table I (the rules),
the membership-function figure and the aggregation figure (worked example 0.57, 45 % → 0.0595).
The number $\eta$ computed here is the right-hand side of the CMDP constraint (Eq. 2) that the
Lagrangian SACD of a later lesson enforces.
""")

code(r"""
import os

import matplotlib.pyplot as plt
import numpy as np

from mergelab.core import fuzzy
from mergelab.core.fuzzy import FuzzyCostLimit
from mergelab.ui.plots.fuzzy import plot_aggregation, plot_memberships, plot_surface

FAST = bool(os.environ.get("MERGELAB_FAST"))
SURFACE_N = 61 if FAST else 201  # grid points per axis for the eta surface
""")

md(r"""
## 1. Why a cost limit, and why should it depend on the person and the traffic?

The merging problem is a constrained MDP: maximise the return while keeping the expected discounted
cost (collisions, unsafe gaps) under a limit,

$$
\max_{\pi} J^R_\pi = \mathbb{E}_\pi\Big[\sum_t \gamma^t r(s_t, a_t)\Big]
\quad \text{s.t.} \quad
J^C_\pi = \mathbb{E}_\pi\Big[\sum_t \gamma^t c(s_t, a_t)\Big] \le \eta .
$$

$\eta$ is the one knob that sets how much risk the learned policy may take. A small $\eta$ gives a
careful driver that may wait long for a gap; a large $\eta$ a brisk one. Two things should move it:

- **the person** — a conservative passenger wants a smaller $\eta$ than an aggressive one;
- **the traffic** — in dense traffic every manoeuvre is riskier, so the same person should get a
  smaller $\eta$ there than on an empty road.

"Conservative", "dense", "small" are words, not numbers. Fuzzy logic turns such words and rules
("IF the driver is neutral AND the traffic is dense THEN the limit is small") into a smooth function
$\eta(\rho, \text{risk})$. The paper uses **Mamdani** inference:

| step | operation | here |
|---|---|---|
| fuzzification | crisp input → degree of membership in each set, $\mu \in [0, 1]$ | `tri`, `trap` |
| rule evaluation | AND = $\min$; an output set's strength = $\max$ over its rules | `firing_strengths` |
| aggregation | clip each output set at its strength ($\min$), union ($\max$) | `aggregate` |
| defuzzification | centroid $\eta = \int u\,\mu(u)\,du \,/ \int \mu(u)\,du$ | `cost_limit` |

The paper writes the rule evaluation as a fuzzy-relation composition,
$\tilde{C} = \bigcup_{k=1}^{9} (\tilde{A}_i \times \tilde{B}_j) \circ \tilde{R}_k$; with the
min–max composition that is exactly the table above.
""")

md(r"""
## 2. Fuzzification: the membership functions

A trapezoid $\mathrm{trap}(a, b, c, d)$ rises linearly from $a$ to $b$, is 1 on $[b, c]$ and falls
to 0 at $d$; a triangle is $\mathrm{tri}(a, b, c) = \mathrm{trap}(a, b, b, c)$:

$$
\mu(x) = \max\Big(0, \min\Big(\frac{x - a}{b - a},\; 1,\; \frac{d - x}{d - c}\Big)\Big).
$$

The sets (SPEC §3):

| variable | universe | sets |
|---|---|---|
| risk level (%) | [0, 100] | conservative trap(0, 0, 30, 50); neutral tri(25, 50, 75); aggressive trap(50, 70, 100, 100) |
| traffic density $\rho$ | [0.5, 1] | low trap(0.5, 0.5, 0.5, 0.7); medium trap(0.5, 0.7, 0.8, 1); high trap(0.8, 1, 1, 1) |
| cost limit $\eta$ | [0, 0.1] | small tri(0, 0, 0.06); medium tri(0.01, 0.05, 0.09); large tri(0.04, 0.1, 0.1) |

Notice the **degenerate shoulders**: "low" has $a = b = c = 0.5$ and "small" has $a = b = 0$. The
formula above then divides by zero. A vertical edge means "membership 1 from the corner on", so the
ramp on that side is replaced by a step.

> **Paper note.** The paper shows the membership functions only as a figure. The corners above are
> read from that figure and chosen so that the paper's worked example comes out exactly
> (strengths 0.25, 0.35, 0.65 and $\eta = 0.0595$).
""")

code(r"""
def my_trap(x, a, b, c, d):
    # From scratch: two ramps, a step instead of a ramp on a vertical edge.
    x = np.asarray(x, dtype=float)
    rise = (x >= a) * 1.0 if b == a else (x - a) / (b - a)
    fall = (x <= d) * 1.0 if d == c else (d - x) / (d - c)
    return np.clip(np.minimum(rise, fall), 0, 1)


def my_tri(x, a, b, c):
    return my_trap(x, a, b, b, c)


# The same through mergelab, for every set of every variable:
for variable in (fuzzy.RISK, fuzzy.DENSITY, fuzzy.ETA):
    x = np.linspace(variable.low, variable.high, 1001)
    for s in variable.sets:
        mine = my_tri(x, *s.params) if s.shape == "tri" else my_trap(x, *s.params)
        assert np.allclose(mine, s(x)), (variable.name, s.name)
print("my_trap/my_tri agree with mergelab.core.fuzzy on all 9 sets")
""")

code(r"""
fig = plot_memberships()
plt.show()
""")

md(r"""
The worked example: density $\rho = 0.57$, risk $45\,\%$.

- risk 45: conservative $= (50 - 45)/(50 - 30) = 0.25$, neutral $= (45 - 25)/(50 - 25) = 0.8$, aggressive $= 0$;
- density 0.57: low $= (0.7 - 0.57)/0.2 = 0.65$, medium $= (0.57 - 0.5)/0.2 = 0.35$, high $= 0$.
""")

code(r"""
m = fuzzy.memberships(0.57, 45)
for variable, sets in m.items():
    print(variable, {name: round(float(mu), 4) for name, mu in sets.items()})
assert np.isclose(m["risk"]["conservative"], 0.25) and np.isclose(m["risk"]["neutral"], 0.8)
assert np.isclose(m["density"]["low"], 0.65) and np.isclose(m["density"]["medium"], 0.35)
""")

md(r"""
## 3. Rule evaluation: Table I

Each rule "IF risk is $A$ AND density is $B$ THEN $\eta$ is $C$" fires with strength
$w = \min(\mu_A(\text{risk}), \mu_B(\rho))$. Several rules can name the same output set; its
strength is the largest of theirs (OR $= \max$). In mergelab the table is *data*:
""")

code(r"""
for (risk_set, density_set), eta_set in fuzzy.TABLE_I.items():
    print(f"IF risk is {risk_set:12s} AND density is {density_set:6s} THEN eta is {eta_set}")
""")

md(r"""
> **Paper note.** The paper's prose says "if traffic density is low and the risk level is
> aggressive, then the cost limit is *small*". Its Table I and its worked example both say
> **large** (an aggressive user on an empty road gets the most freedom). mergelab follows the table.
""")

code(r"""
def my_strengths(mu_risk, mu_density, rules):
    # From scratch: AND = min inside a rule, OR = max across the rules of one output set.
    out = {}
    for (r, d), o in rules.items():
        out[o] = max(out.get(o, 0.0), min(mu_risk[r], mu_density[d]))
    return out


mine = my_strengths(m["risk"], m["density"], fuzzy.TABLE_I)
lib = fuzzy.firing_strengths(0.57, 45)
print({k: round(float(v), 4) for k, v in mine.items()})
assert all(np.isclose(mine[k], lib[k], atol=1e-12) for k in lib)
assert np.allclose([lib["small"], lib["medium"], lib["large"]], [0.25, 0.35, 0.65], atol=1e-9)  # the paper's numbers
""")

md(r"""
## 4. Aggregation and centroid defuzzification

Each output set is **clipped** at its strength, $\min(\mu_C(u), w_C)$ (Mamdani implication), and
the clipped sets are **unioned**, $\mu(u) = \max_C \min(\mu_C(u), w_C)$. The crisp cost limit is the
**centroid** of that area,

$$
\eta = \frac{\int_0^{0.1} u\, \mu(u)\, du}{\int_0^{0.1} \mu(u)\, du},
$$

which mergelab integrates with the trapezoid rule on a uniform grid of `resolution` points
(default 1001, spacing $10^{-4}$).
""")

code(r"""
u = np.linspace(0.0, 0.1, 1001)
my_union = np.maximum.reduce([np.minimum(my_tri(u, *s.params), mine[s.name]) for s in fuzzy.ETA.sets])
my_eta = np.trapezoid(u * my_union, u) / np.trapezoid(my_union, u)

grid, union = fuzzy.aggregate(0.57, 45)
eta = fuzzy.cost_limit(0.57, 45)
assert np.allclose(grid, u) and np.allclose(union, my_union)
assert abs(my_eta - eta) < 1e-12
print(f"eta(0.57, 45 %) = {eta:.5f}   (paper: 0.0595)")
assert abs(eta - 0.0595) <= 2e-4
""")

code(r"""
fig = plot_aggregation(0.57, 45)
plt.show()
""")

md(r"""
The grey areas are the clipped sets, the thick line their union, the green line its centroid — the
paper's aggregation figure. The grid is a parameter; the centroid converges quickly:
""")

code(r"""
for n in (101, 1001, 10001):
    print(f"resolution {n:6d}: eta = {FuzzyCostLimit(resolution=n).cost_limit(0.57, 45):.7f}")
""")

md(r"""
## 5. The surface $\eta(\rho, \text{risk})$

`cost_limit` is vectorised: pass a column of densities and a row of risks and you get the whole
surface at once.
""")

code(r"""
fig = plot_surface(n=SURFACE_N)
plt.show()
rho, risk, eta_surface = fuzzy.surface(SURFACE_N, SURFACE_N)
print(f"eta ranges over [{eta_surface.min():.4f}, {eta_surface.max():.4f}] "
      f"(conservative + dense -> {fuzzy.cost_limit(1.0, 0):.4f}, aggressive + empty road -> {fuzzy.cost_limit(0.5, 100):.4f})")
""")

md(r"""
### The surface is not strictly monotone

One would like $\eta$ to fall whenever traffic gets denser and to rise whenever the user accepts
more risk. Mamdani–centroid inference does **not** guarantee that. The dots on the map mark grid
steps that go the wrong way; let us find them numerically.
""")

code(r"""
wrong = fuzzy.monotonicity_violations(rho, risk, eta_surface)
up, down = wrong["density_up"], wrong["risk_down"]
print(f"{len(up)} grid steps where eta RISES with density, "
      f"at density in ({up[:, 0].min():.2f}, {up[:, 0].max():.2f}), largest step {np.diff(eta_surface, axis=0).max():.2e}")
print(f"{len(down)} grid steps where eta FALLS with risk, "
      f"at risk in ({down[:, 1].min():.1f}, {down[:, 1].max():.1f}) %, largest step {np.diff(eta_surface, axis=1).min():.2e}")
for lo, hi in [(0.6, 0.7), (0.8, 0.9)]:
    inside = (up[:, 0] > lo) & (up[:, 0] < hi)
    print(f"  density band ({lo}, {hi}): {inside.sum()} steps, risk {up[inside, 1].min():.0f}-{up[inside, 1].max():.0f} %")

# How far does eta climb back after a dip? (it should only fall with density and only rise with risk)
rebound = eta_surface - np.minimum.accumulate(eta_surface, axis=0)
drop = np.maximum.accumulate(eta_surface, axis=1) - eta_surface
i, j = np.unravel_index(rebound.argmax(), rebound.shape)
print(f"largest climb back along density: {rebound.max():.4f} (at density {rho[i]:.2f}, risk {risk[j]:.0f} %)")
i, j = np.unravel_index(drop.argmax(), drop.shape)
print(f"largest fall back along risk:     {drop.max():.4f} (at density {rho[i]:.2f}, risk {risk[j]:.0f} %)")

# Along one line: an aggressive user (90 %) as density rises from 0.55 to 0.75
line_rho = np.linspace(0.55, 0.75, 9)
print(np.round(fuzzy.cost_limit(line_rho, 90.0), 5))
""")

md(r"""
Where does it wiggle, and why?

- **$\eta$ rises with density** in the bands $\rho \in (0.6, 0.7)$ (for risk above about 60 %) and
  $\rho \in (0.8, 0.9)$ (risk below about 40 %). There two rules with the *same* consequent hand
  over: e.g. for an aggressive user both "low → large" and "medium → large" fire. The strength of
  "large" is $\max(\mu_\text{low}, \mu_\text{medium})$, which dips to 0.5 at $\rho = 0.6$ and
  returns to 1 at $\rho = 0.7$. Clipping the right-angled "large" triangle lower moves its centroid
  *towards the middle*, so $\eta$ first falls and then climbs back up while the traffic gets denser.
- **$\eta$ falls with risk** for risk in about (39, 61) % near the density edges ($\rho < 0.59$ or
  $\rho > 0.91$): the same hand-over between "neutral" and "aggressive" (or "conservative" and
  "neutral") rules that share an output set.

Each grid step is small, but the dips add up: $\eta$ climbs back by up to about 0.005 along density
and falls back by about 0.003 along risk (3–5 % of the $\eta$ universe, computed above). The trend
still holds end to end — $\eta(0.5, r) > \eta(1, r)$ and $\eta(\rho, 100) > \eta(\rho, 0)$ — but
"denser traffic never allows more risk" is *not* a property of this controller; a learner who plots
$\eta$ against density for one user should expect these bumps. Monotone alternatives exist (Sugeno-type outputs, or sets whose rules never
share a consequent across a hand-over), but the paper uses Mamdani, and so do we.
""")

md(r"""
## 6. Play with it: the live panel

Move the sliders to see the clipped sets, their union, the centroid and $\eta$ redrawn. Pick one
rule of Table I in the first dropdown and change its consequent in the second: the table (edited
cells in red) and the surface change. The panel only calls the tested `mergelab.core.fuzzy` functions.
Without a live kernel (e.g. in CI) it is still built, just not interactive.
""")

code(r"""
from mergelab.ui.widgets.fuzzy import FuzzyPanel

panel = FuzzyPanel(surface_n=31 if FAST else 61)
assert abs(panel.eta - fuzzy.cost_limit(0.57, 45)) < 1e-12
panel.widget
""")

md(r"""
Editing in code works the same way. A `FuzzyCostLimit` is immutable; `with_rule` and `with_set`
return a new, validated system (unknown set names, corners outside a universe or a rule naming a
set that does not exist raise `ValueError`):
""")

code(r"""
prose = fuzzy.DEFAULT.with_rule("aggressive", "low", "small")  # the paper's prose instead of its table
print(f"aggressive user on an empty road: table -> {fuzzy.cost_limit(0.5, 100):.4f}, prose -> {prose.cost_limit(0.5, 100):.4f}")
try:
    fuzzy.cost_limit(1.3, 45)
except ValueError as err:
    print("ValueError:", err)
try:
    FuzzyCostLimit(rules={("aggressive", "low"): "large"}).cost_limit(0.9, 10)
except ValueError as err:
    print("ValueError:", str(err)[:90], "...")
""")

md(r"""
## 7. Exercises

### Exercise 1: a firing strength by hand
A user with risk preference 60 % merges at density 0.75. Compute, **by hand** from the corners of
the sets and Table I, the firing strength of the output set "large" and of "medium". Write your
numbers (not a call to `mergelab`) below.
""")

code(r"""
# Your answer. Working: risk 60 -> conservative 0, neutral (75-60)/25 = 0.6, aggressive (60-50)/20 = 0.5;
# density 0.75 -> low 0, medium 1, high 0.
# large:  max(min(neutral, low), min(aggressive, medium), min(aggressive, low)) = max(0, 0.5, 0) = 0.5
# medium: max(min(conservative, low), min(neutral, medium), min(aggressive, high)) = max(0, 0.6, 0) = 0.6
strength_large = 0.5
strength_medium = 0.6
""")

code(r"""
# Check
s = fuzzy.firing_strengths(0.75, 60)
assert isinstance(strength_large, float) and isinstance(strength_medium, float), "write numbers"
assert abs(strength_large - s["large"]) < 1e-9, f"large: you have {strength_large}, the library says {float(s['large'])}"
assert abs(strength_medium - s["medium"]) < 1e-9, f"medium: you have {strength_medium}, the library says {float(s['medium'])}"
print("correct")
""")

md(r"""
### Exercise 2: a tighter limit in dense traffic
A neutral user (risk 50 %) at density 0.95 gets $\eta \approx 0.032$. Change **one set** (not the
rules) so that this user gets $\eta \le 0.03$, while the paper's worked example stays at
$0.0595 \pm 0.0002$. Use `fuzzy.DEFAULT.with_set(variable, name, shape, params)`.

*Hint:* which rules fire at density 0.95? Which of them pulls $\eta$ upwards?
""")

code(r"""
print("before:", fuzzy.firing_strengths(0.95, 50), fuzzy.cost_limit(0.95, 50))
# Your answer: at 0.95 both "high" (0.75) and "medium" (0.25) fire; neutral+medium -> medium pulls eta up.
# End the medium-density set at 0.9, so 0.95 is only "high" and only "small" fires.
tighter = fuzzy.DEFAULT.with_set("density", "medium", "trap", (0.5, 0.7, 0.8, 0.9))
print("after: ", tighter.cost_limit(0.95, 50))
""")

code(r"""
# Check
assert isinstance(tighter, FuzzyCostLimit)
assert dict(tighter.rules) == dict(fuzzy.TABLE_I), "change a set, not the rules"
changed = [(v, a.name) for v in ("risk", "density", "eta")
           for a, b in zip(getattr(tighter, v).sets, getattr(fuzzy.DEFAULT, v).sets) if a != b]
assert len(changed) == 1, f"change exactly one set; you changed {changed}"
assert tighter.cost_limit(0.95, 50) <= 0.03, tighter.cost_limit(0.95, 50)
assert abs(tighter.cost_limit(0.57, 45) - 0.0595) <= 2e-4
print("correct:", changed[0], "eta =", round(tighter.cost_limit(0.95, 50), 4))
""")

md(r"""
### Exercise 3: find a wiggle
For an aggressive user (risk 90 %), find numerically the interval of densities on which $\eta$
*increases* with density. Evaluate `fuzzy.cost_limit` on a fine grid of densities (at least 201
points) and report the smallest and largest density at which $\eta$ went up since the previous grid
point.
""")

code(r"""
# Your answer
grid_rho = np.linspace(0.5, 1.0, 501)
eta_line = fuzzy.cost_limit(grid_rho, 90.0)
rising = grid_rho[1:][np.diff(eta_line) > 1e-12]
wiggle = (float(rising.min()), float(rising.max()))
print(wiggle)
""")

code(r"""
# Check
lo, hi = wiggle
assert 0.59 <= lo < hi <= 0.71, f"expected an interval inside (0.6, 0.7); got {wiggle}"
assert fuzzy.cost_limit(hi, 90.0) > fuzzy.cost_limit(lo, 90.0) - 1e-12
assert fuzzy.cost_limit(0.7, 90.0) > fuzzy.cost_limit(0.62, 90.0)
print("correct: eta rises with density on", wiggle)
""")

md(r"""
## 8. Summary

- The cost limit $\eta$ of the CMDP encodes how much risk the policy may take; the paper makes it
  a function of the user's risk preference and the traffic density.
- Mamdani inference: fuzzify with `tri`/`trap` (mind the vertical shoulders), AND = min and OR = max
  over the rules of Table I, clip and union the output sets, take the centroid.
- `mergelab.core.fuzzy.cost_limit(density, risk)` does all four steps, for scalars (about 15 µs a call)
  and arrays; `FuzzyCostLimit.with_rule` / `with_set` edit the system, and bad input raises a
  `ValueError` that names the input, its value and its range.
- The worked example reproduces: $(0.57, 45\,\%) \to$ strengths 0.25 / 0.35 / 0.65 $\to \eta = 0.0595$.
- The surface is not strictly monotone: where two rules with the same consequent hand over, the
  clip height dips and the centroid moves back, by up to about 0.005.
- mergelab follows Table I where the paper's prose disagrees with it.

**Next:** the training loop calls `mergelab.core.fuzzy.cost_limit(rho, risk)` once per episode and hands
$\eta$ to the Lagrangian SACD, whose multiplier $\lambda$ grows whenever the episode cost exceeds it.
""")


if __name__ == "__main__":
    write(OUT)
