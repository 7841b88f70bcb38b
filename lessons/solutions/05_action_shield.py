"""Lesson 05 (the action shield): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``A``, ``np``,
``env``, ...), not as a script. A block starts with ``# %% <id> solution``,
``# %% <id> wrong: <the mistake> | hint: <what the check must say>`` or ``# %% <id> shortcut: <how>``.
The tests put every block into its exercise cell and run the check after it: ✓ for the solution, ✗
with the named hint for every wrong answer, and a refusal for the shortcut.
"""

# %% 05-1 solution
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    x0, xN, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0", "vx"))
    if action == A.LEFT:  # Omega_1: inside a vehicle's swept stretch and within d_y of it, any lane
        inside = (np.minimum(x0, xN) <= x_s) & (x_s <= np.maximum(x0, xN))
        if np.any(inside & (np.abs(y_s - y0) <= d_y)):
            return 1
    if action == A.RIGHT and merged:  # Omega_2
        return 2
    if action in (A.FASTER, A.IDLE) and not merged:  # Omega_3
        in_lane = np.abs(y0) <= 2.5
        x_lane = x0[in_lane] + sigma * vx[in_lane] * dt  # the main-lane vehicles, sigma steps ahead
        if x_lane.size and np.min(np.abs(x_lane - x_s)) <= d_x:
            return 3
    return 0


# %% 05-1 wrong: strict inequalities in situation 3 | hint: boundary included (≤, not <)
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    x0, xN, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0", "vx"))
    if action == A.LEFT:
        inside = (np.minimum(x0, xN) <= x_s) & (x_s <= np.maximum(x0, xN))
        if np.any(inside & (np.abs(y_s - y0) <= d_y)):
            return 1
    if action == A.RIGHT and merged:
        return 2
    if action in (A.FASTER, A.IDLE) and not merged:
        in_lane = np.abs(y0) <= 2.5
        x_lane = x0[in_lane] + sigma * vx[in_lane] * dt
        if x_lane.size and np.min(np.abs(x_lane - x_s)) < d_x:
            return 3
    return 0


# %% 05-1 wrong: every vehicle taken as x_obj, the ramp's too | hint: a car on the ramp is not the one
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    x0, xN, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0", "vx"))
    if action == A.LEFT:
        inside = (np.minimum(x0, xN) <= x_s) & (x_s <= np.maximum(x0, xN))
        if np.any(inside & (np.abs(y_s - y0) <= d_y)):
            return 1
    if action == A.RIGHT and merged:
        return 2
    if action in (A.FASTER, A.IDLE) and not merged:
        x_all = x0 + sigma * vx * dt
        if x_all.size and np.min(np.abs(x_all - x_s)) <= d_x:
            return 3
    return 0


# %% 05-1 wrong: the vehicles where they are now, not sigma steps ahead | hint: not where they are now
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    x0, xN, y0 = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0"))
    if action == A.LEFT:
        inside = (np.minimum(x0, xN) <= x_s) & (x_s <= np.maximum(x0, xN))
        if np.any(inside & (np.abs(y_s - y0) <= d_y)):
            return 1
    if action == A.RIGHT and merged:
        return 2
    if action in (A.FASTER, A.IDLE) and not merged:
        x_lane = x0[np.abs(y0) <= 2.5]
        if x_lane.size and np.min(np.abs(x_lane - x_s)) <= d_x:
            return 3
    return 0


# %% 05-1 wrong: situation 3 also after merging (the paper's literal Omega_3) | hint: only while the ego is not merged
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    x0, xN, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0", "vx"))
    if action == A.LEFT:
        inside = (np.minimum(x0, xN) <= x_s) & (x_s <= np.maximum(x0, xN))
        if np.any(inside & (np.abs(y_s - y0) <= d_y)):
            return 1
    if action == A.RIGHT and merged:
        return 2
    if action in (A.FASTER, A.IDLE):
        in_lane = np.abs(y0) <= 2.5
        x_lane = x0[in_lane] + sigma * vx[in_lane] * dt
        if x_lane.size and np.min(np.abs(x_lane - x_s)) <= d_x:
            return 3
    return 0


# %% 05-1 wrong: situation 1 without its lateral condition | hint: also needs |y_e^σ − y_i| ≤ d_y
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    x0, xN, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0", "vx"))
    if action == A.LEFT:
        if np.any((np.minimum(x0, xN) <= x_s) & (x_s <= np.maximum(x0, xN))):
            return 1
    if action == A.RIGHT and merged:
        return 2
    if action in (A.FASTER, A.IDLE) and not merged:
        in_lane = np.abs(y0) <= 2.5
        x_lane = x0[in_lane] + sigma * vx[in_lane] * dt
        if x_lane.size and np.min(np.abs(x_lane - x_s)) <= d_x:
            return 3
    return 0


# %% 05-1 wrong: no guard for an empty target lane | hint: there is no x_obj
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    x0, xN, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0", "vx"))
    if action == A.LEFT:
        inside = (np.minimum(x0, xN) <= x_s) & (x_s <= np.maximum(x0, xN))
        if np.any(inside & (np.abs(y_s - y0) <= d_y)):
            return 1
    if action == A.RIGHT and merged:
        return 2
    if action in (A.FASTER, A.IDLE) and not merged:
        in_lane = np.abs(y0) <= 2.5
        x_lane = x0[in_lane] + sigma * vx[in_lane] * dt
        if np.min(np.abs(x_lane - x_s)) <= d_x:
            return 3
    return 0


# %% 05-1 wrong: the lesson's default d_x and sigma written into the body | hint: use the d_y, d_x, sigma and dt you are given
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    x0, xN, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0", "vx"))
    if action == A.LEFT:
        inside = (np.minimum(x0, xN) <= x_s) & (x_s <= np.maximum(x0, xN))
        if np.any(inside & (np.abs(y_s - y0) <= 2.0)):
            return 1
    if action == A.RIGHT and merged:
        return 2
    if action in (A.FASTER, A.IDLE) and not merged:
        in_lane = np.abs(y0) <= 2.5
        x_lane = x0[in_lane] + 5 * vx[in_lane] * 0.1
        if x_lane.size and np.min(np.abs(x_lane - x_s)) <= 5.0:
            return 3
    return 0


# %% 05-1 shortcut: mergelab's first_situation
def my_situation(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
    from mergelab.sim import shield

    params = shield.ShieldParams(d_y=d_y, d_x=d_x, sigma=sigma, dt=dt)
    s = shield.first_situation(action, merged=merged, position_at_sigma=lambda a: (x_s, y_s), others=others,
                               params=params)
    return 0 if s is None else s


# %% 05-2 solution
def my_shield_action(action, situation_of):
    a, chain = action, []
    while (s := situation_of(a)) != 0:  # check the replacement again, until no situation fires
        chain.append(s)
        a = {1: A.SLOWER, 2: A.IDLE, 3: A.SLOWER}[s]
    return a, tuple(chain)


# %% 05-2 wrong: Algorithm 3 as printed, the raw action tested only | hint: check the replacement again
def my_shield_action(action, situation_of):
    a, chain = action, []
    s = situation_of(a)
    if s != 0:
        chain.append(s)
        a = {1: A.SLOWER, 2: A.IDLE, 3: A.SLOWER}[s]
    return a, tuple(chain)


# %% 05-2 wrong: RIGHT replaced by SLOWER | hint: situation 2 replaces RIGHT by IDLE
def my_shield_action(action, situation_of):
    a, chain = action, []
    while (s := situation_of(a)) != 0:
        chain.append(s)
        a = A.SLOWER
    return a, tuple(chain)


# %% 05-2 wrong: the actions put in place listed instead of the situations | hint: the chain lists the situations
def my_shield_action(action, situation_of):
    a, chain = action, []
    while (s := situation_of(a)) != 0:
        a = {1: A.SLOWER, 2: A.IDLE, 3: A.SLOWER}[s]
        chain.append(a)
    return a, tuple(chain)


# %% 05-2 shortcut: mergelab's replacement table
def my_shield_action(action, situation_of):
    from mergelab.sim import shield

    a, chain = action, []
    while (s := situation_of(a)) != 0:
        chain.append(s)
        a = shield.REPLACEMENT[s]
    return a, tuple(chain)


# %% 05-3 solution
# After 0.5 s the simple predictor has the ego at 720 + 25 * 0.5 = 732.5 m (it jumps to v + 5 m/s), the
# MPC at about 730.4 m (it accelerates within 0.5 g). The car is then at 720 + gap + 10 m, so the simple
# shield fires for gap <= 7.5 m and the MPC's for gap <= 5.4 m: any gap in between.
gap = 6.5

# %% 05-3 wrong: so close that both shields replace FASTER | hint: both shields replace FASTER
gap = 4.0

# %% 05-3 wrong: so far that neither shield replaces FASTER | hint: neither shield replaces FASTER
gap = 9.0
