"""The losses of a SACD update as a function: what one must return, how a run names it, and its checks.

:func:`mergelab.agents.sacd.sacd_losses` is the library's; :class:`~mergelab.agents.sacd.SACD` takes
another of the same signature (``losses(agent, batch) -> dict`` of scalar loss tensors), a learner's own
(lesson 06), and these functions refuse one that cannot be, in one line naming ``losses``.
"""

from __future__ import annotations

from typing import Callable

import torch

from mergelab.agents.replay import Batch

LOSS_NAMES = ("q1_loss", "q2_loss", "cost_loss", "policy_loss", "alpha_loss", "lambda_loss")
"""The losses of one update, in the order they are checked and reported."""


LIBRARY_LOSSES = "mergelab.agents.sacd.sacd_losses"
"""The qualified name of the library's losses function (a run that used it records ``"mergelab"``)."""


def _qualified(fn) -> str:
    return f"{getattr(fn, '__module__', None) or '?'}.{getattr(fn, '__qualname__', type(fn).__name__)}"


def loss_names(constrained: bool) -> tuple[str, ...]:
    """The keys a losses function returns: all of :data:`LOSS_NAMES`, or without the cost critic's and the
    multiplier's when unconstrained."""
    return LOSS_NAMES if constrained else tuple(n for n in LOSS_NAMES if n not in ("cost_loss", "lambda_loss"))


def losses_name(fn: Callable | None) -> str:
    """How a run records its losses function: ``"mergelab"`` for the library's, else its qualified name."""
    if fn is None or _qualified(fn) == LIBRARY_LOSSES:
        return "mergelab"
    return _qualified(fn)


def check_losses_fn(fn) -> Callable | None:
    """``fn`` if it can be a losses function (None: the library's), else ``ValueError`` naming it."""
    if fn is not None and not callable(fn):
        raise ValueError(f"losses={fn!r}; expected a function (agent, batch) -> dict of loss tensors, or None "
                         "for mergelab's sacd_losses")
    return None if _qualified(fn) == LIBRARY_LOSSES else fn


def check_loss_dict(out, fn: Callable, names: tuple[str, ...]) -> dict[str, torch.Tensor]:
    """The losses ``fn`` returned, in the order of ``names``; ``ValueError`` naming ``fn`` if they are not a
    dict with exactly those keys and scalar tensor values that carry a gradient."""
    if not isinstance(out, dict) or set(out) != set(names):
        got = sorted(out) if isinstance(out, dict) else type(out).__name__
        raise ValueError(f"losses={losses_name(fn)} returned {got}; expected a dict with the keys {list(names)}")
    bad = [n for n in names if not (torch.is_tensor(out[n]) and out[n].numel() == 1)]
    if bad:
        raise ValueError(f"losses={losses_name(fn)} returned non-scalar or non-tensor values for {bad}; "
                         "expected scalar torch tensors")
    bad = [n for n in names if not out[n].requires_grad]
    if bad:
        raise ValueError(f"losses={losses_name(fn)} returned {bad} without a gradient (detached, or computed "
                         "under no_grad); expected losses that the step can differentiate")
    return {n: out[n].reshape(()) for n in names}


def check_losses(fn, agent) -> Callable | None:
    """``fn`` checked as ``agent``'s losses function before any training (None: the library's): it must be
    callable and, called once on a batch of two zero transitions, return the keys of :func:`loss_names`.

    Raises
    ------
    ValueError
        Naming ``losses`` and what is wrong, in one line.
    """
    fn = check_losses_fn(fn)
    if fn is None:
        return None
    if not all(hasattr(agent, k) for k in ("losses", "lagrange", "q1", "q2", "policy")):  # a SACD learner
        raise ValueError(f"losses={losses_name(fn)}: the learner is {type(agent).__name__}; a losses function "
                         "replaces SACD's, for the SACD methods only")
    dev, n = agent.device, 2
    zeros = torch.zeros(n, device=dev)
    batch = Batch(torch.zeros(n, agent.obs_dim, device=dev), torch.zeros(n, dtype=torch.long, device=dev), zeros,
                  zeros, torch.zeros(n, agent.obs_dim, device=dev), zeros + agent.config.gamma, zeros, zeros + 0.05)
    with torch.random.fork_rng(devices=[]):
        try:
            out = fn(agent, batch)
        except Exception as err:  # noqa: BLE001 - reported in one line, naming the argument
            raise ValueError(f"losses={losses_name(fn)} raised {type(err).__name__}: {err} on a batch of two "
                             "transitions") from None
    check_loss_dict(out, fn, loss_names(agent.lagrange is not None))
    return fn
