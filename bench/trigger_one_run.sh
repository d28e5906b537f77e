#!/usr/bin/env bash
# One car run at eps = 0.4 under each trigger rule (docs/triggers.md): a Markdown table.
set -euo pipefail
echo "| seed | rule | threshold | replans | J/J̄ |"
echo "|---|---|---|---|---|"
for seed in 0 1; do
  for r in "initial 0.02" "spliced 0.02" "current 0.02" "cost-to-go 0.02" "mahalanobis 0.999" "state 0.2"; do
    set -- $r
    tlqr-drake simulate --scenario car --epsilon 0.4 --seed $seed --trigger $1 --threshold $2 --json --plot "${TMPDIR:-/tmp}/trigger_one_run.png" |
      python3 -c "import json,sys; m=json.load(sys.stdin); print(f\"| {m['seed']} | {m['trigger']} | {m['trigger_threshold']:g} | {m['replans']} | {m['cost_ratio']:.3f} |\")"
  done
  tlqr-drake simulate --scenario car --epsilon 0.4 --seed $seed --algorithm mpc --json --plot "${TMPDIR:-/tmp}/trigger_one_run.png" |
    python3 -c "import json,sys; m=json.load(sys.stdin); print(f\"| {m['seed']} | MPC | — | {m['replans']} | {m['cost_ratio']:.3f} |\")"
done
