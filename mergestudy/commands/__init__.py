"""The study's ``mergelab`` subcommands, registered through the entry-point group ``mergelab.commands``."""
