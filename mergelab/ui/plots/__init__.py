"""Plots: the road and its animations (:mod:`~mergelab.ui.plots.road`), fuzzy inference
(:mod:`~mergelab.ui.plots.fuzzy`) and results (:mod:`~mergelab.ui.plots.results`)."""
