"""Layer 2, the simulation: the merge scenario on highway-env, its MPC on OSQP and the action shield (no torch).

* :mod:`~mergelab.sim.env`: ``OnRampMergeEnv``; :mod:`~mergelab.sim.factory`: :func:`~mergelab.sim.factory.make_env`, the one way to build it with its wrappers;
* :mod:`~mergelab.sim.traffic`, :mod:`~mergelab.sim.vehicles`: the main line and the MPC-driven ego;
* :mod:`~mergelab.sim.mpc`, :mod:`~mergelab.sim.predictors`: prediction and control;
* :mod:`~mergelab.sim.shield`: the paper's action shield as a gymnasium wrapper;
* :mod:`~mergelab.sim.horizon_shield`: the horizon shield (whole predicted horizon, real footprints), same interface;
* :mod:`~mergelab.sim.shield_names`: the shields' and predictors' names, the one list of them;
* :mod:`~mergelab.sim.situation1`: each condition of the paper's situation 1 for a state;
* :mod:`~mergelab.sim.eta_observation`: the cost limit appended to the observation.
"""
