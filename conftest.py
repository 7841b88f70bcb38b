"""Test-wide settings: headless rendering and small budgets (also for the lessons run by nbval)."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MERGELAB_FAST", "1")
os.environ.setdefault("OMP_NUM_THREADS", "2")
