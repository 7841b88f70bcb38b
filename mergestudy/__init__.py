"""mergestudy: the evidence behind mergelab, kept apart from the method.

``mergelab`` is the method (what a learner builds and a researcher imports); this package holds what
was done with it: the paper's numbers and claims, many runs at once (sweeps, the campaign, collecting
finished runs into ``data/``), the statistics, the tables, the claims' verdicts, the studies (the risk
dial, the cost-limit sensitivity, Theorem 1 by Monte Carlo, the shields compared, the dial's scenes),
and the reports and figures made from ``data/``. It reaches ``mergelab`` only through public names.

========================= ================================================================
folder                    what
========================= ================================================================
``paper``                 the paper's own numbers, as data
``experiments``           sweeps, the worker process, Ray, the campaign presets, collecting
``stats``                 every interval and test
``tables``                results tables and curves over seeds
``claims``                the paper's claims and their verdicts
``studies``               risk dial, eta sensitivity, Theorem 1, shields compared, dial scenes
``reports``, ``figures``  generated Markdown and README blocks; figures and the dial widget
``commands``              ``mergelab sweep/table/plot/dial/collect`` (entry-point group
                          ``mergelab.commands``)
========================= ================================================================
"""
