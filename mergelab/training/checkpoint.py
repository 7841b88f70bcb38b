"""Atomic, validated files for training checkpoints and trained policies.

Two kinds of file, both ``torch.save`` archives of plain containers (dicts,
lists, strings, numbers, tensors) that load with ``weights_only=True`` (no
arbitrary pickled code runs when a file is opened):

* ``checkpoint.pt``, kind :data:`CHECKPOINT_KIND`: everything a training run
  needs to continue exactly (networks, optimisers, replay buffer, RNG states,
  counters, the log so far). Large (the replay buffer); never committed.
* ``policy.pt``, kind :data:`POLICY_KIND`: the policy network's weights and the
  metadata needed to run it (method, shapes, shield, cost-limit rule, commit).
  Small; this is what ``data/`` holds.

Writes are atomic: the archive goes to a temporary file in the same directory,
is flushed to disk, and then replaces the target with :func:`os.replace`, so a
crash mid-write leaves the previous file intact. Loads are validated: a missing
file raises ``FileNotFoundError``, a truncated or corrupt file or one of the
wrong kind or method raises ``ValueError``, each naming the path and what was
expected.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

import torch

from mergelab.training.provenance import invocation, record_invocation  # noqa: F401  (re-exported)
from mergelab.training.run_files import CHECKPOINT_FILE

CHECKPOINT_KIND = "mergelab.checkpoint/1"
POLICY_KIND = "mergelab.policy-file/1"
FILE_KINDS = (CHECKPOINT_KIND, POLICY_KIND)


def atomic_write_bytes(path: str | os.PathLike, write) -> Path:
    """Call ``write(fileobj)`` on a temporary file beside ``path``, then move it into place.

    Parameters
    ----------
    path : path-like
        The final file. Its directory must exist.
    write : callable
        Writes the content to the open binary file object it is given.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, lambda f: f.write(text.encode("utf-8")))


def atomic_write_json(path: str | os.PathLike, obj) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically (NaN written as ``null``)."""
    return atomic_write_text(path, json.dumps(nan_to_none(obj), indent=2, sort_keys=False) + "\n")


def nan_to_none(obj):
    if isinstance(obj, float) and obj != obj:
        return None
    if isinstance(obj, dict):
        return {k: nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [nan_to_none(v) for v in obj]
    return obj


def save(obj: dict, path: str | os.PathLike) -> Path:
    """``torch.save`` a dict with a ``"kind"`` entry to ``path`` atomically.

    Raises
    ------
    ValueError
        If ``obj`` is not a dict whose ``"kind"`` is one of :data:`FILE_KINDS`.
    """
    if not isinstance(obj, dict) or obj.get("kind") not in FILE_KINDS:
        found = obj.get("kind") if isinstance(obj, dict) else type(obj).__name__
        raise ValueError(f"refusing to save kind={found!r}; expected one of {FILE_KINDS}")
    return atomic_write_bytes(path, lambda f: torch.save(obj, f))


def load(path: str | os.PathLike, kinds: str | tuple[str, ...] = FILE_KINDS, method: str | None = None) -> dict:
    """Load and validate a checkpoint or policy file.

    Parameters
    ----------
    path : path-like
        The file (a directory is read as ``DIR/checkpoint.pt``).
    kinds : str or tuple of str
        The acceptable kinds (:data:`CHECKPOINT_KIND`, :data:`POLICY_KIND`).
    method : str, optional
        If given, the file's ``"method"`` must equal it.

    Returns
    -------
    dict
        The stored dict.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If it is truncated or corrupt, not a mergelab file, of another kind, or from another method.
    """
    kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (expected a file of kind {' or '.join(kinds)})")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # truncated zip, bad pickle, not a torch file at all
        raise ValueError(f"{path} is not a readable mergelab file (truncated or corrupt?): "
                         f"{type(err).__name__}: {_first_sentence(err)}") from None
    kind = obj.get("kind") if isinstance(obj, dict) else None
    if kind not in kinds:
        raise ValueError(f"{path} has kind={kind!r}; expected {' or '.join(map(repr, kinds))}")
    if method is not None and obj.get("method") != method:
        raise ValueError(f"{path} holds method {obj.get('method')!r}; expected {method!r}")
    return obj


def _first_sentence(err: Exception) -> str:
    text = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return text.split(". ")[0]


def git_commit(cwd: str | os.PathLike | None = None) -> str | None:
    """``git rev-parse HEAD`` of the repository containing ``cwd`` (default: this package), or None."""
    cwd = cwd if cwd is not None else Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def read_json(path: str | os.PathLike) -> dict | None:
    """The JSON object in ``path``, or None if it is missing or not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def remove_stale_temp_files(out: Path) -> list[Path]:
    """Delete the temporary files an interrupted atomic write left in ``out``; return them."""
    stale = [p for p in out.glob(".*.tmp") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def require_keys(state: dict, keys: tuple[str, ...], path: Path) -> None:
    """Refuse a checkpoint that lacks any of ``keys`` (naming them)."""
    missing = [k for k in keys if k not in state]
    if missing:
        raise ValueError(f"{path} lacks {missing}: not a complete checkpoint of this version of mergelab")
