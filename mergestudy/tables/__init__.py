"""Results tables in the paper's layout and curves over training seeds."""
