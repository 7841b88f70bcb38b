"""Write lessons/03_bicycle_mpc.ipynb (without outputs).

Run from the repository root:  .venv/bin/python lessons/_build/build_03.py
Change this script, not the notebook. Solutions: lessons/solutions/03_bicycle_mpc.py.
"""

from __future__ import annotations

from pathlib import Path

import nbtools

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "03_bicycle_mpc.ipynb"

md, code, write = nbtools.builder()
cells = md.cells


md(r"""
# Lesson 03: The kinematic bicycle model and MPC on OSQP

**After this lesson you can**
- write the kinematic bicycle model of highway-env, derive its Jacobians and check them by finite differences
  (and see where the paper's printed $B$ goes wrong);
- discretise the linearised model and build the MPC's quadratic programme: what goes into $P, q, A, l, u$;
- solve it with OSQP, set up once and warm-started, and compare it with a dense scipy solution;
- tell `predict` (pre-executing a candidate decision for the shield) from `execute` (the ego's control);
- read closed-loop plots against the bounds, and the time per solve.

**Where this sits in the paper:** §IV (Model Predictive Control): §IV-A the discrete linear model,
Eqs. (4)–(10); §IV-B the states computation, Eqs. (11)–(13), and Algorithm 1 (MPC and states prediction).
The shield of §V-B (lesson 04) reads the states predicted here.
""")

code(r"""
import os
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
FAST = bool(os.environ.get("MERGELAB_FAST"))

import time

import gymnasium as gym
import ipywidgets as widgets
import matplotlib.pyplot as plt
import numpy as np
import osqp
from IPython.display import display
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle

import mergelab.sim.registration  # registers mergelab/OnRampMerge-v0
from mergelab.core import actions as A
from mergelab.core import dynamics as D
from mergelab.ui.plots import road as plots
from mergelab.sim.mpc import MPC, MPCConfig, reference_states
from mergelab.sim.predictors import others_constant_velocity
from mergelab.sim.vehicles import EgoVehicle
""")

md(r"""
## 1. The kinematic bicycle model

The car is reduced to one front and one rear wheel on its axis. Its state is
$\mathbf X = [x, y, v, \varphi]^\top$ (position of the centre of gravity, speed, heading), its control
$\mathbf U = [a, \delta]^\top$ (acceleration, front steering angle). The velocity of the centre of gravity
makes the **slip angle** $\beta$ with the car's axis:

$$
\dot{\mathbf X} = f(\mathbf X, \mathbf U) =
\begin{bmatrix} v\cos(\varphi + \beta)\\ v\sin(\varphi + \beta)\\ a\\ \dfrac{v}{l_r}\sin\beta \end{bmatrix},
\qquad \beta = \arctan\!\Big(\frac{l_r}{l_f + l_r}\tan\delta\Big).
$$

highway-env integrates exactly this model in `Vehicle.step`, with $l_f = l_r = 2.5$ m (half its 5 m car).

> **Paper note.** Eq. (4) of the paper writes the heading rate as $\frac{v}{l}\sin\beta$ with $l$ the
> wheelbase. highway-env (which drives the simulation) and the standard kinematic bicycle use $l_r$;
> with $l = 5$, $l_r = 2.5$ the paper's rate would be half as large. mergelab follows highway-env,
> so the MPC's model is the simulator's model.
""")

code(r"""
def draw_bicycle(ax, x=0.0, y=0.0, phi=0.35, delta=0.45, l_f=2.5, l_r=2.5):
    c, s = np.cos(phi), np.sin(phi)
    rear = np.array([x - l_r * c, y - l_r * s])
    front = np.array([x + l_f * c, y + l_f * s])
    ax.plot(*np.c_[rear, front], color="k", lw=2)
    for centre, angle in ((rear, phi), (front, phi + delta)):  # the two wheels
        d = 0.6 * np.array([np.cos(angle), np.sin(angle)])
        ax.plot(*np.c_[centre - d, centre + d], color="#1f4e79", lw=6, solid_capstyle="butt")
    beta = D.slip_angle(delta, l_f, l_r)
    ax.annotate("", xy=(x + 3 * np.cos(phi + beta), y + 3 * np.sin(phi + beta)), xytext=(x, y),
                arrowprops=dict(arrowstyle="->", color="#c00000", lw=2))
    ax.text(x + 3.1 * np.cos(phi + beta), y + 3.1 * np.sin(phi + beta), "  $v$", color="#c00000")
    ax.plot([x, x + 4 * c], [y, y + 4 * s], ls=":", color="grey")
    ax.plot([x, x + 4], [y, y], ls=":", color="grey")
    ax.text(x + 1.4, y + 0.15, r"$\varphi$")
    ax.text(x + 2.0, y + 1.35, r"$\beta$", color="#c00000")
    fd = front + 1.6 * np.array([np.cos(phi + delta), np.sin(phi + delta)])
    ax.plot(*np.c_[front, fd], ls=":", color="#1f4e79")
    ax.text(*(fd + [0.1, 0.0]), r"$\delta$", color="#1f4e79")
    ax.plot(x, y, "o", color="k")
    ax.text(x - 0.2, y - 0.7, "CG")
    ax.text(*((rear + np.array([x, y])) / 2 + [0.2, -0.8]), "$l_r$")
    ax.text(*((front + np.array([x, y])) / 2 + [0.2, -0.8]), "$l_f$")
    ax.set_aspect("equal")
    ax.axis("off")


fig, ax = plt.subplots(figsize=(6, 3.5))
draw_bicycle(ax)
ax.set_title("kinematic bicycle: state $[x, y, v, \\varphi]$, control $[a, \\delta]$")
plt.show()
""")

md(r"""
From scratch, in a few lines, then the same through `mergelab.core.dynamics` and through highway-env's own
`Vehicle.step`: all three must agree.
""")

code(r"""
def f_scratch(X, U, l_f=2.5, l_r=2.5):
    x, y, v, phi = X
    a, delta = U
    beta = np.arctan(l_r / (l_f + l_r) * np.tan(delta))
    return np.array([v * np.cos(phi + beta), v * np.sin(phi + beta), a, v * np.sin(beta) / l_r])


X = np.array([10.0, 2.0, 20.0, 0.1])
U = np.array([1.0, 0.2])
assert np.allclose(f_scratch(X, U), D.f(X, U))

# highway-env: the same explicit-Euler step
network = RoadNetwork()
network.add_lane("a", "b", StraightLane([0.0, 0.0], [500.0, 0.0]))
road = Road(network)
car = Vehicle(road, X[:2].copy(), heading=X[3], speed=X[2])
car.act({"acceleration": U[0], "steering": U[1]})
car.step(0.1)
assert np.allclose([*car.position, car.speed, car.heading], X + 0.1 * f_scratch(X, U))
print("f(X, U) =", D.f(X, U).round(4))
""")

md(r"""
## 2. The Jacobians, derived

The MPC linearises $f$ about a reference $(\mathbf X_r, \mathbf U_r)$: $\dot{\mathbf e}_X = A\,\mathbf e_X + B\,\mathbf e_U$
with $A = \partial f / \partial \mathbf X$, $B = \partial f / \partial \mathbf U$. Write $c = \cos(\varphi+\beta)$,
$s = \sin(\varphi+\beta)$ and, by the chain rule on $\beta = \arctan(k \tan\delta)$, $k = l_r / L$, $L = l_f + l_r$:

$$
\beta' = \frac{d\beta}{d\delta} = \frac{k\sec^2\delta}{1 + k^2\tan^2\delta}
       = \frac{l_r L}{L^2\cos^2\delta + l_r^2\sin^2\delta}.
$$

Then

$$
A = \begin{bmatrix} 0&0&c&-v s\\ 0&0&s&v c\\ 0&0&0&0\\ 0&0&\frac{\sin\beta}{l_r}&0 \end{bmatrix},\qquad
B = \begin{bmatrix} 0&-v s\,\beta'\\ 0&v c\,\beta'\\ 1&0\\ 0&\frac{v\cos\beta}{l_r}\,\beta' \end{bmatrix}.
$$

The check: central finite differences of $f$, column by column.
""")

code(r"""
def finite_difference_jacobians(f, X, U, h=1e-6):
    A = np.column_stack([(f(X + h * e, U) - f(X - h * e, U)) / (2 * h) for e in np.eye(4)])
    B = np.column_stack([(f(X, U + h * e) - f(X, U - h * e)) / (2 * h) for e in np.eye(2)])
    return A, B


rng = np.random.default_rng(0)
worst = 0.0
for _ in range(100):
    X = np.array([*rng.uniform(-50, 50, 2), rng.uniform(0, 30), rng.uniform(-np.pi, np.pi)])
    U = np.array([rng.uniform(-5, 5), rng.uniform(-np.pi / 8, np.pi / 8)])
    A_fd, B_fd = finite_difference_jacobians(f_scratch, X, U)
    A_an, B_an = D.jacobians(X, U)
    worst = max(worst, np.max(np.abs(A_an - A_fd) / np.maximum(np.abs(A_fd), 1)),
                np.max(np.abs(B_an - B_fd) / np.maximum(np.abs(B_fd), 1)))
print(f"largest relative error of the analytic Jacobians: {worst:.1e}")
assert worst < 1e-5
""")

md(r"""
> **Paper note: the printed $B$ has typos.** Eq. (6) of the paper prints, for the steering column,
> the denominator $(l_f+l_r)^2\cos^2\delta_r + l_r\tan^2\delta_r$ (it should be
> $L^2\cos^2\delta + l_r^{2}\sin^2\delta$), a **minus** sign in the second row ($\partial \dot y/\partial\delta$
> is $+v\cos(\varphi+\beta)\beta'$), and $v/l$ in the last row where the model has $v/l_r$.
> `mergelab.core.dynamics.paper_B` is the printed matrix; the finite differences decide.
""")

code(r"""
X = np.array([0.0, 0.0, 20.0, 0.1])
for delta in (0.0, 0.2, np.pi / 8):
    U = np.array([0.0, delta])
    _, B_fd = finite_difference_jacobians(f_scratch, X, U)
    ours, paper = D.jacobians(X, U)[1][:, 1], D.paper_B(X, U)[:, 1]
    print(f"delta = {delta:.3f}   finite diff {B_fd[:, 1].round(3)}   ours {ours.round(3)}   paper {paper.round(3)}")
""")

md(r"""
At $\delta = 0$ (the MPC's reference steering) the denominators agree, but the sign of row 2 and the $1/l$ of
row 4 are still wrong: a controller built on the printed $B$ would steer the wrong way in $y$.

## 3. Discretisation and the linear time-varying model

Forward Euler with the simulation step $\Delta t = 0.1$ s: $A_k = I + A\,\Delta t$, $B_k = B\,\Delta t$.
Linearised about a nominal trajectory $\bar{\mathbf X}_k$ (control 0), the errors $\mathbf e_k = \mathbf X_k - \bar{\mathbf X}_k$
evolve as

$$
\mathbf e_{k+1} = A_k \mathbf e_k + B_k \mathbf u_k + \mathbf d_k,\qquad
\mathbf d_k = \bar{\mathbf X}_k + f(\bar{\mathbf X}_k, 0)\,\Delta t - \bar{\mathbf X}_{k+1},
$$

the paper's Eq. (7) plus the term $\mathbf d_k$, which is zero when the reference is itself a trajectory of the
model (a straight lane at constant speed) and carries the curvature of a sine lane otherwise.
`mergelab.core.dynamics.linearise` does all $N$ steps in one vectorised call (a Python loop over $k$ costs
about ten times more). How good is the linear prediction? Against the nonlinear model, for a gentle steering sequence:
""")

code(r"""
x0 = np.array([0.0, 0.0, 22.0, 0.0])
N, dt = 10, 0.1
controls = np.column_stack([np.full(N, 1.0), np.linspace(0.05, -0.05, N)])
nominal = np.vstack([x0, D.rollout(x0, np.zeros((N, 2)), dt)])   # straight ahead, no control
Ak, Bk, ck = D.linearise(nominal[:-1], np.zeros((N, 2)), dt)
x, linear = x0, []
for k in range(N):
    x = Ak[k] @ x + Bk[k] @ controls[k] + ck[k]
    linear.append(x)
linear = np.array(linear)
truth = D.rollout(x0, controls, dt)
print("largest position error of the linear model over 1 s: %.3f m" % np.abs(linear - truth)[:, :2].max())
fig, ax = plt.subplots(figsize=(7, 2.5))
ax.plot(truth[:, 0], truth[:, 1], "o-", label="nonlinear (highway-env)")
ax.plot(linear[:, 0], linear[:, 1], "x--", label="linearised, discretised")
ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]"); ax.legend(); ax.invert_yaxis()
plt.show()
""")

md(r"""
## 4. The QP and OSQP

Cost and constraints of the paper, Eqs. (10)–(11), with the reference of §IV-B: the centre line of the target
lane, $s_r(k) = s_r(k-1) + v_r\Delta t$ from the projection of the ego on it, the lane's heading, speed $v_r$,
reference control $0$:

$$
\min_{\mathbf e, \mathbf u}\ \sum_{k=1}^{N} \mathbf e_k^\top Q\,\mathbf e_k + \sum_{k=0}^{N-1}\mathbf u_k^\top P\,\mathbf u_k
\quad\text{s.t.}\quad \mathbf e_0 = 0,\ \ \mathbf e_{k+1} = A_k\mathbf e_k + B_k\mathbf u_k + \mathbf d_k,\ \
|a_k| \le 0.5g,\ \ |\delta_k| \le \pi/8 .
$$

OSQP solves $\min \tfrac12 z^\top P z + q^\top z$ s.t. $l \le A z \le u$. With
$z = [\mathbf e_0, \dots, \mathbf e_N, \mathbf u_0, \dots, \mathbf u_{N-1}]$ (the **sparse** formulation: states and
inputs are both variables):
- $P = 2\,\mathrm{blkdiag}(0, Q, \dots, Q, P, \dots, P)$ (constant), $q = 0$ (constant: the cost is on the errors);
- $A$: identity rows for $\mathbf e_0$, rows $\mathbf e_{k+1} - A_k\mathbf e_k - B_k\mathbf u_k$ for the dynamics, identity rows
  for the controls. Its **sparsity pattern never changes**; only the values of $A_k, B_k$ do;
- $l = u = [0, \mathbf d_0, \dots, \mathbf d_{N-1}]$ on the dynamics rows, $\mp[a_{\max}, \delta_{\max}]$ on the control rows.

So `mergelab.sim.mpc.MPC` calls `OSQP.setup` **once** and, on every call, only `update(l=..., u=..., Ax=...)`
and solves from the previous solution (warm start). Here is the constraint matrix, and the same QP set up
by hand with OSQP:
""")

code(r"""
mpc = MPC()
lane = StraightLane([0.0, 0.0], [1000.0, 0.0])
x0 = np.array([50.0, 1.0, 20.0, 0.0])                        # 1 m off the lane centre
ref = reference_states(lane, x0[:2], v_r=20.0, horizon=mpc.config.horizon, dt=mpc.config.dt)
qp = mpc.qp(x0, ref)
print({k: getattr(v, "shape", None) for k, v in qp.items()}, "non-zeros of A:", qp["A"].nnz)

fig, ax = plt.subplots(figsize=(5, 4))
ax.spy(qp["A"], markersize=2)
ax.set_title("constraint matrix A: errors | controls")
plt.show()

# from scratch: OSQP on the same matrices
solver = osqp.OSQP()
solver.setup(qp["P"], qp["q"], qp["A"], qp["l"], qp["u"], verbose=False, eps_abs=1e-8, eps_rel=1e-8)
res = solver.solve(raise_error=False)
n_x = 4 * (mpc.config.horizon + 1)
u_scratch = res.x[n_x:].reshape(-1, 2)

sol = mpc.solve(x0, ref)
assert sol.solved and np.allclose(u_scratch, sol.controls, atol=1e-3)
dense = mpc.solve_dense(x0, ref)   # the condensed problem by scipy's lsq_linear
assert abs(dense.objective - sol.objective) <= 1e-3 * max(1, dense.objective)
print(f"objective OSQP {sol.objective:.5f}, dense scipy {dense.objective:.5f}; first control {sol.controls[0].round(4)}")
""")

md(r"""
## 5. `predict` versus `execute`

Algorithm 1 uses the MPC twice. `predict(vehicle, action)` maps a **candidate** decision to (target lane, $v_r$) with
`mergelab.core.actions.target_lane_index` and `reference_speed` ($v_r = v \pm \Delta v$, $\Delta v = 5$ m/s), solves the QP
and returns the predicted states $\mathbf X_1..\mathbf X_N$ (rows at $\Delta t..N\Delta t$); the vehicle is untouched. The
shield reads row $\sigma - 1$ (0.5 s ahead). `execute(vehicle)` is the low-level controller called at every
simulation step: the first control of the QP toward the vehicle's current `target_lane_index` and `target_speed`,
which the ego sets from the executed decision with the same two functions.

> **Paper note.** The authors' code used different speed steps for prediction and execution, so the shield judged a
> manoeuvre the car would not drive. In mergelab both go through `mergelab.core.actions` with one $\Delta v$, and both
> solve the same QP: after a decision, the first `execute` reproduces `predict`'s trajectory (a test checks it).

If OSQP does not report *solved* (or anything fails), both return a defined **fallback** (brake at $0.5g$ without
going backwards, steer to hold the current lane), count it in `mpc.fallback_count`, and never raise into the
environment (`info["mpc_fallbacks"]`).
""")

code(r"""
env = gym.make("mergelab/OnRampMerge-v0", config={"density": 0.7})
env.reset(seed=2)
u_env = env.unwrapped
ego, mpc = u_env.vehicle, u_env.vehicle.controller
assert isinstance(mpc, MPC)
while ego.lane_index != ("b", "c", 1):       # drive up the ramp to the acceleration lane
    env.step(A.IDLE)
paths = {A.ACTION_NAMES[a]: mpc.predict(ego, a) for a in (A.LEFT, A.IDLE, A.FASTER, A.SLOWER)}
ax = plots.draw_road(env, xlim=(ego.position[0] - 20, ego.position[0] + 60), predicted=paths,
                     title="predicted ego states over the horizon for four decisions")
ax.legend(loc="lower right", fontsize=7)
plt.show()
""")

md(r"""
## 6. Closed loop

The ego drives up the ramp (IDLE), merges (LEFT as soon as it is on the acceleration lane), then speeds up
(FASTER). Path, speed, steering and acceleration against the bounds $|a| \le 0.5g$, $|\delta| \le \pi/8$:
""")

code(r"""
env.reset(seed=5)
ego, mpc = u_env.vehicle, u_env.vehicle.controller
log, decisions = [], []
for step in range(16):
    if ego.lane_index == ("b", "c", 1):
        action = A.LEFT
    elif ego.lane_index[2] == 0 and ego.lane_index[0] in ("b", "c"):
        action = A.FASTER if step % 4 == 0 else A.IDLE
    else:
        action = A.IDLE
    decisions.append(action)
    _, _, terminated, truncated, info = env.step(action)
    log.append([*ego.position, ego.speed, ego.heading, ego.action["acceleration"], ego.action["steering"]])
    if terminated or truncated:
        break
log = np.array(log)
t = 0.5 * np.arange(1, len(log) + 1)
print("fallbacks:", info["mpc_fallbacks"], " crashed:", info["crashed"], " merged:", info["merged"])

fig, axes = plt.subplots(4, 1, figsize=(9, 9), layout="constrained")
plots.draw_road(env, ax=axes[0], xlim=(log[0, 0] - 40, log[-1, 0] + 20), predicted={"path": log[:, :2]})
axes[1].plot(t, log[:, 2]); axes[1].set_ylabel("v [m/s]")
axes[2].plot(t, log[:, 5]); axes[2].axhline(np.pi / 8, ls="--", c="r"); axes[2].axhline(-np.pi / 8, ls="--", c="r")
axes[2].set_ylabel("steering [rad]")
axes[3].plot(t, log[:, 4]); axes[3].axhline(0.5 * 9.81, ls="--", c="r"); axes[3].axhline(-0.5 * 9.81, ls="--", c="r")
axes[3].set_ylabel("a [m/s²]"); axes[3].set_xlabel("t [s] (sampled at each decision)")
plt.show()
assert np.all(np.abs(log[:, 4]) <= 0.5 * 9.81) and np.all(np.abs(log[:, 5]) <= np.pi / 8)
""")

md(r"""
## 7. Time per solve

`mergelab bench mpc` measures, in one run, the warm-started solve, a fresh set-up-and-solve, scipy's dense solve and
the latency of a whole decision (shield check with its prediction, plus five `execute` calls). The goals are
$\le 150\ \mu s$ per warm solve and $\le 2$ ms per decision; the paper allows 50 ms. A small version here:
""")

code(r"""
from mergelab.run.bench.mpc import collect_problems, time_solvers

problems = collect_problems(60 if FAST else 300)
times = time_solvers(problems)
for name, ts in times.items():
    us = np.array(ts) * 1e6
    print(f"{name:>6s}: median {np.median(us):7.1f} us   p95 {np.percentile(us, 95):7.1f} us")
print("fresh / warm: x%.1f" % (np.median(times["fresh"]) / np.median(times["warm"])))
""")

md(r"""
## 8. Interactive: what does the MPC predict?

Choose the ego's state and a decision; the panel draws the MPC's predicted trajectory over the horizon on the road,
with the other vehicles' constant-velocity predictions ($x_i(N) = x_i(0) + N v_i \Delta t$, what the shield compares
against). Everything drawn comes from `MPC.predict` and `mergelab.sim.predictors.others_constant_velocity`.
""")

code(r"""
panel_env = gym.make("mergelab/OnRampMerge-v0", config={"density": 0.8})
panel_env.reset(seed=7)
panel = panel_env.unwrapped


def show_prediction(x=705.0, y=5.0, speed=22.0, heading=0.0, action="LEFT"):
    ego = panel.vehicle
    ego.position = np.array([x, y], dtype=float)
    ego.speed, ego.heading = float(speed), float(heading)
    ego.lane_index = panel.road.network.get_closest_lane_index(ego.position, ego.heading)
    ego.target_lane_index = ego.lane_index
    predicted = ego.controller.predict(ego, A.as_index(action))
    others = others_constant_velocity(panel.traffic(), horizon=len(predicted), dt=0.1)
    ax = plots.draw_road(panel_env, xlim=(x - 40, x + 60), predicted={f"MPC predict({action})": predicted},
                         title=f"lane {ego.lane_index}, v = {speed:.0f} m/s")
    for x0_, y0_, xN_ in zip(others["x0"], others["y0"], others["xN"]):
        ax.plot([x0_, xN_], [y0_, y0_], color="#7f7f7f", lw=3, alpha=0.5)
    ax.legend(loc="lower right", fontsize=7)
    plt.show()
    return predicted


controls_panel = widgets.interactive(
    show_prediction,
    x=widgets.FloatSlider(value=705.0, min=640.0, max=770.0, step=1.0, description="x [m]"),
    y=widgets.FloatSlider(value=5.0, min=-1.0, max=11.5, step=0.25, description="y [m]"),
    speed=widgets.FloatSlider(value=22.0, min=10.0, max=30.0, step=0.5, description="v [m/s]"),
    heading=widgets.FloatSlider(value=0.0, min=-0.3, max=0.3, step=0.01, description="phi [rad]"),
    action=widgets.Dropdown(options=["LEFT", "IDLE", "RIGHT", "FASTER", "SLOWER"], value="LEFT"),
)
display(controls_panel)
""")

md(r"""
## 9. Exercises

### Exercise 1: the input Jacobian by hand
Write `my_B(X, U)`, the $4\times 2$ matrix $\partial f / \partial \mathbf U$ of the bicycle model (with $l_f = l_r = 2.5$),
from the derivation of §2. The check compares it with finite differences at random points.
""")

code(r"""
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    L = l_f + l_r
    beta = np.arctan(l_r / L * np.tan(delta))
    db = l_r * L / (L**2 * np.cos(delta) ** 2 + l_r**2 * np.sin(delta) ** 2)
    return np.array([[0.0, -v * np.sin(phi + beta) * db],
                     [0.0, v * np.cos(phi + beta) * db],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) * db / l_r]])
""")

code(r"""
rng = np.random.default_rng(42)
for _ in range(20):
    X = np.array([0.0, 0.0, rng.uniform(0, 30), rng.uniform(-np.pi, np.pi)])
    U = np.array([rng.uniform(-4, 4), rng.uniform(-np.pi / 8, np.pi / 8)])
    _, B_fd = finite_difference_jacobians(f_scratch, X, U)
    assert np.allclose(my_B(X, U), B_fd, atol=1e-5), (X, U)
print("Exercise 1: correct")
""")

md(r"""
### Exercise 2: weigh the steering more
The steering weight is `p_delta` (default 100). Before running anything, predict: with `p_delta = 1000`, does LEFT
from the other lane take **longer** to come within 0.25 m of the new lane centre, and does it **overshoot more**?
Then measure with `lane_change(config)` below and set the two booleans.
""")

code(r"""
def two_lane_road():
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [5000.0, 0.0], width=5.0))
    net.add_lane("a", "b", StraightLane([0.0, 5.0], [5000.0, 5.0], width=5.0))
    return Road(net, np_random=np.random.RandomState(0))


def lane_change(config, seconds=5.0, speed=22.0):
    # (time to come within 0.25 m of the new centre [s], overshoot past it [m]) of LEFT from y = 5 to y = 0
    road = two_lane_road()
    ego = EgoVehicle(road, [100.0, 5.0], 0.0, speed, target_lane_index=("a", "b", 1), controller=MPC(config))
    road.vehicles = [ego]
    ego.decide(A.LEFT)
    ys = []
    for _ in range(int(seconds / 0.1)):
        ego.act(); ego.step(0.1); ys.append(ego.position[1])
    ys = np.array(ys)
    reach = 0.1 * (1 + np.flatnonzero(np.abs(ys) < 0.25)[0])
    return float(reach), float(max(0.0, -ys.min()))


default = lane_change(MPCConfig())
heavy = lane_change(MPCConfig(p_delta=1000.0))
print("p_delta = 100 :", default, "   p_delta = 1000:", heavy)

takes_longer = True          # your prediction, then your measurement
overshoots_more = True
""")

code(r"""
assert takes_longer == (heavy[0] > default[0]), "look at the times to reach the lane centre"
assert overshoots_more == (heavy[1] > default[1]), "look at the overshoots"
print("Exercise 2: correct. Penalising the steering delays it, and a late correction overshoots.")
""")

md(r"""
### Exercise 3: how short may the horizon be?
A short horizon sees the new lane centre only a few steps ahead and turns in too hard. Find the **smallest** horizon
`N` (between 2 and 10) for which LEFT overshoots the new lane centre by less than 0.25 m, using `lane_change`.
""")

code(r"""
overshoot = {N: lane_change(MPCConfig(horizon=N))[1] for N in range(2, 11)}
print({N: round(o, 3) for N, o in overshoot.items()})
smallest_horizon = min(N for N, o in overshoot.items() if o < 0.25)
""")

code(r"""
expected = next(N for N in range(2, 11) if lane_change(MPCConfig(horizon=N))[1] < 0.25)
assert smallest_horizon == expected, f"the smallest N with overshoot < 0.25 m is not {smallest_horizon}"
assert smallest_horizon > 2
print(f"Exercise 3: correct, N = {smallest_horizon}: below it, LEFT overshoots by 0.25 m or more.")
""")

md(r"""
## 10. Summary

- The kinematic bicycle model $f(\mathbf X, \mathbf U)$ with slip angle $\beta$ is highway-env's own vehicle model;
  `mergelab.core.dynamics` gives $f$, its analytic Jacobians (checked by finite differences; the paper's printed $B$ has
  a wrong denominator, a wrong sign and $l$ for $l_r$) and the Euler discretisation, vectorised over the horizon.
- The MPC's QP is sparse in (errors, controls): $P$ and $q$ are constant, the pattern of $A$ is fixed, so OSQP is set up
  once and each call updates $l$, $u$, $A_x$ and warm-starts: about a hundred microseconds per solve, several times
  faster than a fresh set-up, and it agrees with a dense scipy solution.
- `predict` and `execute` solve the same problem for the same decision (same $\Delta v$, same target lane); a failed
  solve falls back to braking and holding the lane, counted, never raised.
- Weights and horizon shape the manoeuvre: a heavier steering weight or a short horizon make LEFT overshoot.

**Next:** lesson 04 uses `MPC.predict` inside the action shield (Algorithm 3) to replace unsafe decisions.
""")


if __name__ == "__main__":
    write(OUT)
