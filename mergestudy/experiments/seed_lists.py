"""Seeds and lists as a command line writes them: ``0-4``, ``0,2,7``, ``sacd,sacd-lag-tm`` (used by
:mod:`mergestudy.experiments.sweep` and :mod:`mergestudy.experiments.campaign`)."""

from __future__ import annotations

import re


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> ``[0, 1, 2, 3, 4]``; ``"0,2,7"`` and mixtures such as ``"0-2,9"`` too.

    Raises
    ------
    ValueError
        If ``text`` is empty, a part is not ``k`` or ``a-b`` with ``0 <= a <= b``, or a seed repeats.
    """
    seeds: list[int] = []
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise ValueError(f"seeds={text!r}; expected integers >= 0 and ranges a-b with a <= b, "
                             "separated by commas (e.g. 0-4 or 0,2,7)")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        seeds += range(lo, hi + 1)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds={text!r} repeats a seed")
    return seeds


def parse_list(text: str, name: str = "algos") -> list[str]:
    """``"sacd,sacd-lag-tm"`` -> ``["sacd", "sacd-lag-tm"]``.

    Raises
    ------
    ValueError
        If the list is empty or repeats an entry.
    """
    items = [s.strip() for s in str(text).split(",") if s.strip()]
    if not items:
        raise ValueError(f"{name}={text!r}; expected a comma-separated list")
    if len(set(items)) != len(items):
        raise ValueError(f"{name}={text!r} repeats an entry")
    return items


def seed_ranges(seeds: list[int]) -> str:
    """``[0, 1, 2, 4]`` -> ``"0-2,4"``."""
    parts, i = [], 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts.append(str(seeds[i]) if i == j else f"{seeds[i]}-{seeds[j]}")
        i = j + 1
    return ",".join(parts)
