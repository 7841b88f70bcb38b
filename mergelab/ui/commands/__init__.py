"""One module per ``mergelab`` subcommand (see :mod:`mergelab.ui.cli`)."""
