"""One module per ``mergelab`` subcommand (see :mod:`mergelab.cli`)."""
