#!/usr/bin/env bash
# The validation measurements behind the design decisions in the README (seeds 900 000+, the
# training range; never test seeds): oracles, the clearance check on and off, and exploring
# through it. V3=the --out-dir of a pipeline run with --no-explore-clearance (the README's
# runs/pipeline-v3); the other rows use the shipped weights.
set -euo pipefail
cd "$(dirname "$0")/.."
PG=${PG:-.venv/bin/pushgrasp}
V3=${V3:-runs/pipeline-v3}
N=${EPISODES:-20}
run() { "$PG" evaluate --seed 900000 --episodes "$N" --workers 1 "$@"; }
for fam in pile dense packed; do
  run --family "$fam" --policy oracle
  run --family "$fam" --policy oracle-free
  run --family "$fam" --policy grasp-paper
  run --family "$fam" --policy grasp-paper --clearance
  run --family "$fam" --policy grasp --weights "$V3/grasp.safetensors" --no-clearance
  run --family "$fam" --policy grasp --weights "$V3/grasp.safetensors"
  run --family "$fam" --policy grasp
  run --family "$fam" --policy full --threshold 0.7 --weights "$V3/push.safetensors" \
      --grasp-weights "$V3/grasp_for_push.safetensors"
  run --family "$fam" --policy full --threshold 0.7
done
