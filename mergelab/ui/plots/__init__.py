"""Plots: the road and its animations (:mod:`~mergelab.ui.plots.road`), fuzzy inference
(:mod:`~mergelab.ui.plots.fuzzy_plots`) and results (:mod:`~mergestudy.figures.sweep_figures`)."""
