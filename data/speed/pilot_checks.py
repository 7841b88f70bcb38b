"""Wall time to the pass mark of one seed's async run, as ``mergelab bench pass`` makes it (batch 128, bfloat16,
checks stopped early), with the checks as they are and with smaller evaluation chunks and an earlier verdict.

Usage: ``python data/speed/pilot_checks.py SEED [SEED ...]`` runs, for each seed, the benchmark's async run
with chunks of 50 scenes and ``pass_verdict_lag = 1000`` (as committed) and with 25 and 500, one after the
other (which goes first alternates from seed to seed), and prints one JSON line per run. Neither setting can
change a verdict or the step of the pass (both are fixed by the schedule); only the time changes. (At the
commit that made ``pilot_checks.json`` the chunk size was a module constant that this script set; it is now
``TrainConfig.pass_chunk_episodes``, which ``configs`` sets for the async runs.)
"""

import json
import sys

from mergelab.bench.pass_speed import configs, run_once

VARIANTS = ({"chunk_episodes": 50, "verdict_lag": 1000}, {"chunk_episodes": 25, "verdict_lag": 500})

for k, seed in enumerate(int(s) for s in sys.argv[1:]):
    for variant in VARIANTS if k % 2 == 0 else VARIANTS[::-1]:
        (cfg,) = [c for s, m, c in configs(seeds=seed + 1, verdict_lag=variant["verdict_lag"],
                                           async_agent={"batch_size": 128, "update_precision": "bfloat16"},
                                           async_chunk_episodes=variant["chunk_episodes"])
                  if s == seed and m == "async"]
        print(json.dumps({**variant, **run_once(cfg)}), flush=True)
