"""Lesson 03 (the bicycle model and MPC): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``np``,
``D``, ``lane_change``, ``MPCConfig``, ...), not as a script. A block starts with
``# %% <id> solution``, ``# %% <id> wrong: <the mistake> | hint: <what the check must say>`` or
``# %% <id> shortcut: <how>`` (a function that only calls the library function it should replace).
The tests put every block into its exercise cell and run the check after it: ✓ for the solution,
✗ for the placeholder and for every other block, each wrong answer with its own hint.
"""


# %% 03-1 solution
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    L = l_f + l_r
    beta = np.arctan(l_r / L * np.tan(delta))
    db = l_r * L / (L**2 * np.cos(delta) ** 2 + l_r**2 * np.sin(delta) ** 2)  # beta' = d beta / d delta
    return np.array([[0.0, -v * np.sin(phi + beta) * db],
                     [0.0, v * np.cos(phi + beta) * db],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) * db / l_r]])


# %% 03-1 wrong: the paper's printed B (minus sign in row 2, v / l in row 4, its denominator) | hint: the paper's printed B
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    L = l_f + l_r
    beta = np.arctan(l_r / L * np.tan(delta))
    db = l_r * L / (L**2 * np.cos(delta) ** 2 + l_r * np.tan(delta) ** 2)
    return np.array([[0.0, -v * np.sin(phi + beta) * db],
                     [0.0, -v * np.cos(phi + beta) * db],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) * db / L]])


# %% 03-1 wrong: the chain rule forgotten (d beta / d delta taken as 1) | hint: the chain rule
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    beta = np.arctan(l_r / (l_f + l_r) * np.tan(delta))
    return np.array([[0.0, -v * np.sin(phi + beta)],
                     [0.0, v * np.cos(phi + beta)],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) / l_r]])


# %% 03-1 wrong: only the sign of row 2 taken from the paper | hint: the paper prints a minus
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    L = l_f + l_r
    beta = np.arctan(l_r / L * np.tan(delta))
    db = l_r * L / (L**2 * np.cos(delta) ** 2 + l_r**2 * np.sin(delta) ** 2)
    return np.array([[0.0, -v * np.sin(phi + beta) * db],
                     [0.0, -v * np.cos(phi + beta) * db],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) * db / l_r]])


# %% 03-1 shortcut: mergelab's jacobians
def my_B(X, U, l_f=2.5, l_r=2.5):
    return D.jacobians(X, U, l_f, l_r)[1]


# %% 03-2 solution
def my_linearise(X_ref, U_ref, dt, l_f=2.5, l_r=2.5):
    A, B = D.jacobians(X_ref, U_ref, l_f, l_r)            # (N, 4, 4) and (N, 4, 2) along the reference
    Ak = np.eye(4) + A * dt                               # forward Euler
    Bk = B * dt
    nxt = X_ref + D.f(X_ref, U_ref, l_f, l_r) * dt        # one Euler step of the nonlinear model
    ck = nxt - np.einsum("kij,kj->ki", Ak, X_ref) - np.einsum("kij,kj->ki", Bk, U_ref)
    return Ak, Bk, ck


# %% 03-2 wrong: A_k = A dt, without the identity | hint: the identity carries the state over
def my_linearise(X_ref, U_ref, dt, l_f=2.5, l_r=2.5):
    A, B = D.jacobians(X_ref, U_ref, l_f, l_r)
    Ak = A * dt
    Bk = B * dt
    nxt = X_ref + D.f(X_ref, U_ref, l_f, l_r) * dt
    ck = nxt - np.einsum("kij,kj->ki", Ak, X_ref) - np.einsum("kij,kj->ki", Bk, U_ref)
    return Ak, Bk, ck


# %% 03-2 wrong: no affine term | hint: keeps the model exact on the reference
def my_linearise(X_ref, U_ref, dt, l_f=2.5, l_r=2.5):
    A, B = D.jacobians(X_ref, U_ref, l_f, l_r)
    Ak = np.eye(4) + A * dt
    Bk = B * dt
    ck = np.zeros_like(X_ref)
    return Ak, Bk, ck


# %% 03-2 wrong: the affine term without B_k U_k | hint: subtract B_k U_k in c_k too
def my_linearise(X_ref, U_ref, dt, l_f=2.5, l_r=2.5):
    A, B = D.jacobians(X_ref, U_ref, l_f, l_r)
    Ak = np.eye(4) + A * dt
    Bk = B * dt
    nxt = X_ref + D.f(X_ref, U_ref, l_f, l_r) * dt
    ck = nxt - np.einsum("kij,kj->ki", Ak, X_ref)
    return Ak, Bk, ck


# %% 03-2 shortcut: mergelab's linearise
def my_linearise(X_ref, U_ref, dt, l_f=2.5, l_r=2.5):
    return D.linearise(X_ref, U_ref, dt, l_f, l_r)


# %% 03-3 solution
# A ten times heavier steering weight delays the correction (1.0 s -> 1.5 s to come within 0.25 m of the
# new centre) and, because the correction comes late, overshoots more (0.15 m -> 0.51 m).
takes_longer = True
overshoots_more = True

# %% 03-3 wrong: "a heavier steering weight steers more gently, so it overshoots less" | hint: overshoots_more: the simulator disagrees
takes_longer = True
overshoots_more = False

# %% 03-3 wrong: "a heavier steering weight steers harder" | hint: takes_longer: the simulator disagrees
takes_longer = False
overshoots_more = True

# %% 03-4 solution
overshoot = {N: lane_change(MPCConfig(horizon=N))[1] for N in range(2, 11)}
print({N: round(o, 3) for N, o in overshoot.items()})
smallest_horizon = min(N for N, o in overshoot.items() if o < 0.25)

# %% 03-4 wrong: the horizon with the least overshoot, not the smallest one that is good enough | hint: look for the smallest N
overshoot = {N: lane_change(MPCConfig(horizon=N))[1] for N in range(2, 11)}
smallest_horizon = min(overshoot, key=overshoot.get)

# %% 03-4 wrong: the threshold read as "at most 0.3 m" | hint: still overshoots
overshoot = {N: lane_change(MPCConfig(horizon=N))[1] for N in range(2, 11)}
smallest_horizon = min(N for N, o in overshoot.items() if o < 0.3)
