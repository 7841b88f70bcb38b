"""Lesson 06 (Lagrangian SACD): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``np``, ...),
not as a script. A block starts with ``# %% <id> solution`` or ``# %% <id> wrong: <the mistake>``.
The tests put every block into its exercise cell and run the check after it: ✓ for the solution,
✗ for the placeholder and for every wrong answer.
"""

# %% 06-1 solution
costs_ = np.array([0.2, 0.0]); discounts_ = np.array([0.99, 0.99**3]); dones_ = np.array([0.0, 1.0]); vc_next = np.array([0.5, 0.7])
# y_c = c + gamma^m (1 - done) * sum_a pi(a|s') Q_c,targ(s', a)
y_c_answer = costs_ + discounts_ * (1 - dones_) * vc_next

# %% 06-1 wrong: the terminated window bootstraps anyway
costs_ = np.array([0.2, 0.0]); discounts_ = np.array([0.99, 0.99**3]); dones_ = np.array([0.0, 1.0]); vc_next = np.array([0.5, 0.7])
y_c_answer = costs_ + discounts_ * vc_next

# %% 06-1 wrong: the next-state value not discounted
costs_ = np.array([0.2, 0.0]); discounts_ = np.array([0.99, 0.99**3]); dones_ = np.array([0.0, 1.0]); vc_next = np.array([0.5, 0.7])
y_c_answer = costs_ + (1 - dones_) * vc_next

# %% 06-2 solution
# J(lambda) = -lambda (Q_c - eta); dJ/dlambda = -(Q_c - eta), so gradient descent raises lambda when
# Q_c > eta (+1) and lowers it when Q_c < eta (-1).
answers = {(0.10, 0.05): 1, (0.02, 0.05): -1}

# %% 06-2 wrong: the sign of the gradient step reversed
answers = {(0.10, 0.05): -1, (0.02, 0.05): 1}
