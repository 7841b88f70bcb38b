"""What the paper reports, as data: its result tables, to set beside ours."""
