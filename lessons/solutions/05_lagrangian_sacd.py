"""Solutions of lesson 05 (Lagrangian SACD). Run: python lessons/solutions/05_lagrangian_sacd.py"""

import numpy as np

# Exercise 1: y_c = c + gamma^m (1 - done) * sum_a pi(a|s') Q_c,targ(s', a)
costs = np.array([0.2, 0.0])
discounts = np.array([0.99, 0.99 ** 3])
dones = np.array([0.0, 1.0])
vc_next = np.array([0.5, 0.7])
y_c = costs + discounts * (1 - dones) * vc_next
assert np.allclose(y_c, [0.695, 0.0])

# Exercise 2: J(lambda) = -lambda (Q_c - eta); dJ/dlambda = -(Q_c - eta), so gradient descent
# raises lambda when Q_c > eta (+1) and lowers it when Q_c < eta (-1).
answers = {(0.10, 0.05): 1, (0.02, 0.05): -1}
print(y_c, answers)
