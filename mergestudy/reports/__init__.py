"""Generated Markdown: the blocks of the README and the documents that come from ``data/``."""
