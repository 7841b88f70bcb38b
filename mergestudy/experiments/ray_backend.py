"""The sweep's Ray backend: every run a Ray task of one CPU, on a cluster or on a local instance.

A local instance listens on the loopback address only (:func:`start_local_ray`). Every node of a
cluster must have mergelab installed and see the sweep directory at the same path.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Callable


def start_local_ray(**kwargs) -> None:
    """Start a local Ray instance whose servers listen on the loopback address only.

    ``ray.init`` turns a loopback node address into the machine's external one (so that other nodes
    could join); a local sweep needs no other node, so that one translation is switched off while the
    instance starts, and the address it came up on is checked.

    Raises
    ------
    RuntimeError
        If Ray came up on another address anyway (the instance is shut down first).
    """
    import ray
    import ray._private.services as services

    translate = services.resolve_ip_for_localhost
    services.resolve_ip_for_localhost = lambda host: host
    try:
        ray.init(include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1", **kwargs)
    finally:
        services.resolve_ip_for_localhost = translate
    addresses = {n["NodeManagerAddress"] for n in ray.nodes()}
    if addresses != {"127.0.0.1"}:
        ray.shutdown()
        raise RuntimeError(f"the local Ray instance came up on {sorted(addresses)}, not 127.0.0.1 only")


def run_ray(todo: list, address: str | None, jobs: int | None, started: Callable, done: Callable,
            run: Callable, failed: Callable) -> None:
    """``run(spec_dict) -> record`` for every spec of ``todo`` as Ray tasks, at most ``jobs`` in flight.

    ``started(spec)`` and ``done(record)`` report progress; ``failed(spec, error)`` makes the record of
    a task whose worker died.

    Raises
    ------
    ValueError
        If Ray is not installed.
    """
    try:
        import ray
    except ImportError:
        raise ValueError("backend='ray' needs Ray, which is not installed: pip install 'mergelab[ray]' "
                         "(or pip install 'ray>=2.9'); the local backend needs nothing extra") from None
    started_here = not ray.is_initialized()
    if started_here:
        if address is None:
            start_local_ray()
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
    flight = {}
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run)
        limit = jobs or len(todo)
        queue = list(todo)
        while queue or flight:
            while queue and len(flight) < limit:
                s = queue.pop(0)
                started(s)
                flight[remote.remote(asdict(s))] = s
            ready, _ = ray.wait(list(flight), num_returns=1, timeout=1.0)
            for ref in ready:
                s = flight.pop(ref)
                try:
                    rec = ray.get(ref)
                except Exception as err:  # the task or its worker died
                    rec = failed(s, err)
                done(rec)
    except KeyboardInterrupt:
        for ref in list(flight):
            ray.cancel(ref, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()
