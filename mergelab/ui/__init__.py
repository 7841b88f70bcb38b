"""Layer 5, the faces: what a person touches. Nothing imports this layer.

* :mod:`~mergelab.ui.cli` and :mod:`~mergelab.ui.commands`: the ``mergelab`` command;
* :mod:`~mergelab.ui.plots`: road pictures, animations, fuzzy and result plots;
* :mod:`~mergelab.ui.widgets`: the lessons' interactive panels.
"""
