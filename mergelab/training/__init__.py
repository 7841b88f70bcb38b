"""Layer 4, training one run: the method registry, the harness, evaluation, checkpoints, logs.

* :mod:`~mergelab.training.methods`: the one registry of methods (name -> learner, switches, shield);
* :mod:`~mergelab.training.trainer`: train and resume one run (:func:`~mergelab.training.trainer.train`);
* :mod:`~mergelab.training.harness`: the loop every method shares (episodes, logs, checkpoints);
* :mod:`~mergelab.training.evaluation`: evaluation episodes and their metrics;
* :mod:`~mergelab.training.seeds`: the seed band of every use of the environment, disjoint;
* :mod:`~mergelab.training.checkpoint`: atomic files, weights-only loading;
* :mod:`~mergelab.training.run_files`: the names of a run directory's files;
* :mod:`~mergelab.training.logs`: the CSV logs a run writes, and reading them back.
"""
