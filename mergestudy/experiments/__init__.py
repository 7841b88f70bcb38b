"""Many runs at once: sweeps, one run in its own process, the Ray backend, the campaign and its plan,
and collecting finished runs into ``data/``."""
