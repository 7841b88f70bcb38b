"""Layer 1, the mathematics: pure functions on numpy and scipy (no highway-env, no torch, no plots).

* :mod:`~mergelab.core.actions`: the five meta-actions by name;
* :mod:`~mergelab.core.checks`: the one check of an integer or number argument;
* :mod:`~mergelab.core.costs`: reward and cost terms;
* :mod:`~mergelab.core.cmdp`: a tabular CMDP solved exactly and by primal-dual iteration;
* :mod:`~mergelab.core.dynamics`: the kinematic bicycle model and its Jacobians;
* :mod:`~mergelab.core.fuzzy`: Mamdani inference of the cost limit.
"""
