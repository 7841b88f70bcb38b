"""The method's speed: one module per ``mergelab bench TARGET``, each printing ratios against a baseline
measured in the same run."""
