"""Fixtures shared by several test modules."""

from __future__ import annotations

import pytest


@pytest.fixture
def local_ray():
    """A local Ray instance (2 CPUs, loopback only) for the test, shut down after it; the test is skipped
    when Ray is not installed or cannot start on this machine. Yields the ``ray`` module."""
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'mergelab[ray]')")
    try:
        from mergestudy.experiments.ray_backend import start_local_ray

        start_local_ray(num_cpus=2)
    except Exception as err:  # pragma: no cover - depends on the machine
        pytest.skip(f"a local Ray instance could not start: {err}")
    try:
        yield ray
    finally:
        ray.shutdown()
