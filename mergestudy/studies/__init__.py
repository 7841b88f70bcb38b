"""The studies beyond the tables: the risk dial and its scenes, the cost-limit sensitivity, Theorem 1
by Monte Carlo, the shields compared."""
