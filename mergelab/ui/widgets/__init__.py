"""Interactive panels for the lessons (ipywidgets): fuzzy cost limit, shield explorer, risk dial, driving."""
