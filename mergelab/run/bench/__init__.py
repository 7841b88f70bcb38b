"""Benchmarks: one module per ``mergelab bench TARGET``.

Each module defines ``register(subparsers)`` like a command module. Every
benchmark measures its baseline in the same run and prints ratios.
"""
