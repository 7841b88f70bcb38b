"""Steps to the pass mark of async runs, as ``mergelab bench pass`` makes them, at another minibatch size.

Usage: ``python data/speed/pilot_batch_size.py BATCH`` prints, and appends to ``pilot_bBATCH.jsonl`` in the
working directory, one JSON line per seed (0-4). ``pilot_batch_size.json`` collects the lines of the runs
that finished (batch sizes 64 and 128, side by side, beside other work: their steps, not their wall times).
"""

import json
import sys

from mergelab.bench.pass_speed import configs, run_once

batch = int(sys.argv[1])
for seed, mode, cfg in configs(seeds=5, agent={"batch_size": batch}):
    if mode == "async":
        r = run_once(cfg)
        print(json.dumps(r), flush=True)
        with open(f"pilot_b{batch}.jsonl", "a") as f:
            f.write(json.dumps(r) + "\n")
