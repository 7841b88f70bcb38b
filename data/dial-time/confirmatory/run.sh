#!/usr/bin/env bash
# The confirmatory dial runs of data/dial-time/preregistration.md: per-level SACD-λ-TM at risk 10 % and
# 90 %, training seeds 5-9, the dial-time settings, then 1000 fresh medium scenes (seeds 105000 + i).
# Usage: run.sh CODE_DIR OUT_DIR RISK   (one worker per risk level, one core each; run it again to resume)
# CODE_DIR is a checkout of the commit the preregistration names; OUT_DIR receives RISK/seedS/.
set -euo pipefail
code=$1 out=$2 risk=$3
export PYTHONPATH="$code" OMP_NUM_THREADS=1 SDL_VIDEODRIVER=offscreen MPLBACKEND=Agg
for seed in 5 6 7 8 9; do
    dir="$out/risk$risk/seed$seed"
    [ -f "$dir/eval_medium.json" ] && continue
    if [ ! -f "$dir/trained" ]; then
        if [ -f "$dir/checkpoint.pt" ]; then
            mergelab train --resume "$dir" --quiet
        else
            mergelab train --algo sacd-lag-tm --risk "$risk" --seed "$seed" --steps 50000 --out "$dir" \
                --eval-every 5000 --eval-episodes 100 --quiet --config lambda_cost_estimate=episode \
                "env.cost={'tight_merge': 0.1, 'merge_headway': 1.0}" "env.reward={'waiting': -0.25}"
        fi
        touch "$dir/trained"   # the run reached its 50 000 steps (a marker, not committed)
    fi
    mergelab evaluate --policy "$dir/policy.pt" --density medium --episodes 1000 --seed-base 105000 \
        --json "$dir/eval_medium.json"
done
