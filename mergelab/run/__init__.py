"""Layer 4, orchestration: wires environment, shield, agent and cost limit together.

* :mod:`~mergelab.run.methods`: the one registry of trainable methods;
* :mod:`~mergelab.run.train`: the one training harness (logs, checkpoints, resume);
* :mod:`~mergelab.run.evaluate`: evaluation episodes and their metrics;
* :mod:`~mergelab.run.sweep`: methods x seeds, locally or on Ray; tables and curves;
* :mod:`~mergelab.run.checkpoint`: atomic files, weights-only loading;
* :mod:`~mergelab.run.theorem1`: the Monte-Carlo check of the paper's Theorem 1, for any shield;
* :mod:`~mergelab.run.shield_report`: the shields side by side (collision rates, Theorem 1);
* :mod:`~mergelab.run.bench`: the ``mergelab bench`` measurements.
"""
