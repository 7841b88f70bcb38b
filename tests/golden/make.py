"""Regenerate ``training.json``, the golden runs ``tests/test_golden.py`` compares with.

Run it only when a change is *meant* to alter training (say so in the commit):
``python tests/golden/make.py``. Each case is a fixed-seed, one-thread training
run; what is kept is its log without the wall-time column, a SHA-256 of the
final policy weights, the sum of each weight tensor, and the machine it ran on.

Bit for bit holds for one machine: another CPU (another vendor, or other vector
instructions) takes other floating-point paths in the matrix kernels, and the
losses then differ in the seventh digit while every episode stays the same.
``tests/test_golden.py`` therefore compares bit for bit where :func:`machine`
equals the recorded one, and elsewhere the episodes exactly and the numbers to
a tolerance.
"""

from __future__ import annotations

import csv
import hashlib
import json
import platform
import sys
import tempfile
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent
STEPS = 600
CASES = {
    "sacd-lag-tm": {"algo": "sacd-lag-tm", "risk": 50.0},
    "sacd-lag-tm-fixed-eta": {"algo": "sacd-lag-tm", "cost_limit": 0.05},
    "dueling-dqn": {"algo": "dueling-dqn"},
}


def config(case: str):
    from mergelab.training.trainer import TrainConfig

    return TrainConfig(steps=STEPS, seed=0, epoch_steps=150, checkpoint_every=STEPS, threads=1,
                       agent={"learning_starts": 200, "hidden_sizes": (64, 64)}, **CASES[case])


def weights_sha256(policy_file: Path) -> str:
    """SHA-256 over the policy's tensors, in key order (names and bytes)."""
    state = torch.load(policy_file, weights_only=True)["policy"]
    h = hashlib.sha256()

    def walk(prefix: str, obj) -> None:
        if isinstance(obj, dict):
            for k in sorted(obj):
                walk(f"{prefix}/{k}", obj[k])
        elif isinstance(obj, torch.Tensor):
            h.update(prefix.encode())
            h.update(obj.detach().cpu().contiguous().numpy().tobytes())

    walk("", state)
    return h.hexdigest()


def weights_sums(policy_file: Path) -> dict[str, float]:
    """The sum of each of the policy's tensors (float64), by key path: a fingerprint that a tolerance can read."""
    state = torch.load(policy_file, weights_only=True)["policy"]
    sums: dict[str, float] = {}

    def walk(prefix: str, obj) -> None:
        if isinstance(obj, dict):
            for k in sorted(obj):
                walk(f"{prefix}/{k}", obj[k])
        elif isinstance(obj, torch.Tensor) and obj.is_floating_point():
            sums[prefix] = float(obj.detach().double().sum())

    walk("", state)
    return sums


def machine() -> dict:
    """What decides the floating-point paths of the CPU kernels: the CPU's vendor, the vector instructions
    torch uses on it, and the torch version."""
    vendor = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            vendor = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("vendor_id")), vendor)
    except OSError:
        pass
    return {"vendor": vendor, "cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "torch": torch.__version__}


def run_case(case: str, out: Path) -> dict:
    """Train ``case`` into ``out``; its log (no wall time), weights hash and weight sums."""
    from mergelab.training.trainer import train

    train(config(case), out)
    with open(out / "log.csv", newline="") as f:
        log = [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(f)]
    return {"log": log, "policy_sha256": weights_sha256(out / "policy.pt"),
            "weights_sums": weights_sums(out / "policy.pt")}


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        golden = {"machine": machine(), "cases": {case: run_case(case, Path(tmp) / case) for case in CASES}}
    (HERE / "training.json").write_text(json.dumps(golden, indent=1) + "\n")
    print(f"wrote {HERE / 'training.json'}", file=sys.stderr)
