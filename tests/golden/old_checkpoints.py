"""Agent checkpoints written by an older mergelab, which today's code must load and continue exactly.

``sacd_checkpoints.pt`` holds, for a plain and a risk-conditioned SACD, the ``state_dict()`` after a
few updates and the statistics of the updates that follow it, as written by mergelab at commit
56776d2 (before the update was one method and lambda a :class:`~mergelab.agents.lagrange.Lagrange`)
with ``python tests/golden/old_checkpoints.py``, on the machine of :func:`make.machine`
(``tests/test_sacd_update.py`` compares bit for bit there, elsewhere to rounding). Do not
regenerate it with a newer version: it stands for the checkpoints users already have.
"""

from __future__ import annotations

from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent
FILE = HERE / "sacd_checkpoints.pt"
OBS_DIM, N_ACTIONS = 6, 5
CONFIG = dict(hidden_sizes=(8, 8), lr_policy=3e-3, lr_critic=3e-3, lr_cost_critic=3e-3, lr_alpha=3e-3,
              lr_lambda=3e-2)
CASES = {"sacd": {}, "sacd-risk-episode": {"lambda_cost_estimate": "episode", "episode_window": 2}}
BEFORE, AFTER = 4, 3
"""Updates before the checkpoint, and updates after it whose statistics are kept."""


def batch(seed: int, size: int = 32):
    """A fixed random batch whose etas spread over the risk-conditioned agent's bins."""
    from mergelab.agents.replay import Batch

    g = torch.Generator().manual_seed(seed)
    etas = 0.02 + torch.rand(size, generator=g) * 0.06
    obs, next_obs = torch.randn(size, OBS_DIM, generator=g), torch.randn(size, OBS_DIM, generator=g)
    obs[:, -1] = next_obs[:, -1] = etas / 0.1
    return Batch(obs=obs, actions=torch.randint(0, N_ACTIONS, (size,), generator=g),
                 rewards=torch.randn(size, generator=g), costs=torch.rand(size, generator=g) * 0.3,
                 next_obs=next_obs, discounts=torch.full((size,), 0.99 ** 3),
                 dones=(torch.rand(size, generator=g) < 0.1).float(), etas=etas)


def agent(case: str, seed: int = 3):
    from mergelab.agents.risk import RiskConditionedSACD
    from mergelab.agents.sacd import SACD, SACDConfig

    cls = RiskConditionedSACD if "risk" in case else SACD
    return cls(OBS_DIM, N_ACTIONS, SACDConfig(**CONFIG, **CASES[case]), seed=seed)


def episodes(case: str) -> list[tuple[float, float]]:
    """Training episodes (cost, eta) the episode estimate remembers before the checkpoint."""
    return [(0.1, 0.025), (0.0, 0.075), (0.3, 0.025), (0.02, 0.075), (0.05, 0.045)] if "episode" in case else []


if __name__ == "__main__":
    import copy
    import sys

    sys.path.insert(0, str(HERE))
    import make

    out = {"machine": {k: str(v) for k, v in make.machine().items()}, "cases": {}}
    for case in CASES:
        ag = agent(case)
        for cost, eta in episodes(case):
            ag.record_episode(cost, eta)
        for k in range(BEFORE):
            ag.update(batch(k))
        state = copy.deepcopy(ag.state_dict())  # state_dict() shares the live tensors
        stats = [ag.update(batch(BEFORE + k)) for k in range(AFTER)]
        out["cases"][case] = {"state": state, "stats": [list(s.items()) for s in stats]}
    torch.save(out, FILE, _use_new_zipfile_serialization=False)  # the compact format
    print(f"wrote {FILE}")
