"""Helper processes of one training run: how they start, talk, fail and end.

The asynchronous collection (:mod:`mergelab.training.async_offpolicy`) runs its actor in a
:class:`Worker`, and the pass mark (:mod:`mergelab.training.passmark`) its evaluations. A worker is a
child process that answers the messages it is sent on a pipe:

* **Start.** With multiprocessing's ``forkserver`` context where the platform has one (a server process
  imports torch and the simulator once, :data:`PRELOAD`, and forks each worker from that clean state),
  else ``spawn``; never a plain ``fork`` of a process that runs torch. The caller's script is not
  imported again in the worker (multiprocessing would, and run a script without a ``__main__`` guard a
  second time): a worker runs functions of mergelab only. In the child, one torch thread,
  deterministic kernels, and Ctrl-C ignored: the parent decides when its helpers stop.
* **Talk.** Pickled messages on a :func:`multiprocessing.Pipe`; tensors travel as numpy arrays
  (:func:`to_numpy`, :func:`to_torch`), so that no shared-memory handles cross the pipe.
* **Fail.** An exception in the child is sent back as its traceback and raised in the parent as
  :class:`WorkerFailed`; a child that dies without a word (killed, out of memory) is noticed on the next
  wait and reported with its exit code.
* **End.** :meth:`Worker.close` asks the child to stop, then terminates and at last kills it if it
  does not; a child whose parent has gone sees its pipe close and exits, so no helper outlives its run.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import sys
import traceback
from contextlib import contextmanager
from typing import Callable

import numpy as np

PRELOAD = ("torch", "torch._dynamo", "highway_env", "mergelab.sim.env", "mergelab.sim.mpc",
           "mergelab.sim.horizon_shield", "mergelab.training.actor", "mergelab.training.passmark")
"""Modules the forkserver imports once, so that each worker starts in a fraction of a second instead of
seconds (``torch._dynamo`` is what ``torch.use_deterministic_algorithms`` imports on its first call)."""
STOP = ("stop",)
"""The message that ends a worker's loop."""
CLOSE_TIMEOUT = 5.0
"""Seconds a worker is given to stop by itself before it is terminated (then as long again, then killed)."""
POLL_INTERVAL = 0.2
"""Seconds between checks that a worker being waited for is still alive."""


class WorkerFailed(RuntimeError):
    """A helper process raised an exception (its traceback is in the message) or ended unexpectedly."""


def context():
    """The multiprocessing context of the helpers: ``forkserver`` (preloading :data:`PRELOAD`) or ``spawn``."""
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(list(PRELOAD))
        return ctx
    return mp.get_context("spawn")


def start_server() -> None:
    """Start the forkserver now: it imports :data:`PRELOAD` while the caller goes on with its own set-up,
    so that the first worker need not wait for it (nothing to do under ``spawn``)."""
    if context().get_start_method() == "forkserver":
        from multiprocessing import forkserver

        with _script_left_out():
            forkserver.ensure_running()


def to_numpy(obj):
    """``obj`` with every tensor in its dicts, lists and tuples replaced by a numpy copy (to cross a pipe)."""
    import torch

    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu().numpy().copy()
    if isinstance(obj, dict):
        return {k: to_numpy(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(to_numpy(v) for v in obj)
    return obj


def to_torch(obj):
    """The inverse of :func:`to_numpy`: numpy arrays back to tensors."""
    import torch

    if isinstance(obj, np.ndarray):
        return torch.from_numpy(obj.copy())
    if isinstance(obj, dict):
        return {k: to_torch(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(to_torch(v) for v in obj)
    return obj


@contextmanager
def _script_left_out():
    """While a worker starts, hide the main module's file and spec from multiprocessing's start-up data."""
    main = sys.modules.get("__main__")
    saved = {k: main.__dict__[k] for k in ("__file__", "__spec__") if main is not None and k in main.__dict__}
    try:
        for k in saved:
            if k == "__spec__":
                main.__spec__ = None
            else:
                del main.__dict__[k]
        yield
    finally:
        main.__dict__.update(saved)


def _child(target: Callable, conn, args: tuple) -> None:
    """The child's entry point: settle the process, run ``target(conn, *args)``, report a failure."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        import torch

        torch.set_num_threads(1)
        torch.use_deterministic_algorithms(True)
        target(conn, *args)
    except (EOFError, BrokenPipeError):  # the parent has gone: nothing to report to
        pass
    except BaseException:  # noqa: BLE001 - everything goes back to the parent
        try:
            conn.send(("error", traceback.format_exc()))
        except (OSError, EOFError):
            pass
    finally:
        conn.close()


class Worker:
    """A helper process running ``target(conn, *args)``; see the module docstring.

    ``target`` receives messages with ``conn.recv()`` until it gets :data:`STOP` (or the pipe closes) and
    answers with ``conn.send``; it must be importable by name (a module-level function).
    """

    def __init__(self, target: Callable, *args, name: str = "mergelab-worker"):
        ctx = context()
        self.conn, child = ctx.Pipe()
        self.name = name
        self.process = ctx.Process(target=_child, args=(target, child, args), name=name, daemon=True)
        with _script_left_out():
            self.process.start()
        child.close()

    @property
    def pid(self) -> int | None:
        return self.process.pid

    def send(self, message) -> None:
        try:
            self.conn.send(message)
        except (OSError, EOFError):
            raise self._ended() from None

    def ready(self) -> bool:
        """Whether an answer is waiting (never blocks)."""
        try:
            return self.conn.poll(0)
        except (OSError, EOFError):
            raise self._ended() from None

    def recv(self, interrupted: Callable[[], bool] | None = None):
        """The next answer, waiting for it; None if ``interrupted()`` becomes true first.

        Raises
        ------
        WorkerFailed
            If the child raised (its traceback is in the message) or ended.
        """
        try:
            while not self.conn.poll(POLL_INTERVAL):
                if interrupted is not None and interrupted():
                    return None
                if not self.process.is_alive() and not self.conn.poll(0):
                    raise self._ended()
            message = self.conn.recv()
        except (OSError, EOFError):
            raise self._ended() from None
        if isinstance(message, tuple) and message and message[0] == "error":
            raise WorkerFailed(f"the {self.name} process failed:\n{message[1]}")
        return message

    def _ended(self) -> WorkerFailed:
        self.process.join(timeout=1.0)
        return WorkerFailed(f"the {self.name} process ended unexpectedly (exit code {self.process.exitcode})")

    def close(self) -> None:
        """Stop the child (asked, then terminated, then killed) and reap it."""
        if self.process.is_alive():
            try:
                self.conn.send(STOP)
            except (OSError, EOFError):
                pass
            self.process.join(timeout=CLOSE_TIMEOUT)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=CLOSE_TIMEOUT)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()

    def __enter__(self) -> "Worker":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
