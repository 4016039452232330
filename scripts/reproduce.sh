#!/usr/bin/env bash
# Every result in the README, from the shipped weights, on test seeds (1 000 000 onwards):
# Table 1 on all four suites (pile, dense and packed scene families on EPISODES test seeds each,
# challenging: 2 episodes per arrangement), the full-system evaluations, the τ sweep, the
# oracle/random rows, simulator speed and decision latency, and the pictures. About 80 minutes
# on a 2-core CPU (the pile table alone took 18 minutes at 100 episodes).
#   scripts/reproduce.sh                 # everything
#   EPISODES=20 scripts/reproduce.sh     # a quicker, noisier pass
# Results go to results/, pictures to docs/.
set -euo pipefail
cd "$(dirname "$0")/.."
PG=${PG:-.venv/bin/pushgrasp}
EP=${EPISODES:-100}
SWEEP_EP=${SWEEP_EPISODES:-50}
W=${WORKERS:-2}

"$PG" table --suite pile --episodes "$EP" --workers "$W" --out results/table-pile --cards
"$PG" table --suite dense --episodes "$EP" --workers "$W" --out results/table-dense
"$PG" table --suite packed --episodes "$EP" --workers "$W" --out results/table-packed
"$PG" table --suite challenging --episodes 24 --workers "$W" --out results/table-challenging
for tau in 0.7 0.8; do
  "$PG" evaluate --policy full --threshold "$tau" --episodes "$EP" --workers "$W" \
    --out "results/full_$tau.json" --card src/pushgrasp/weights/push.json
done
"$PG" sweep --thresholds 0.5,0.6,0.7,0.8,0.9 --episodes "$SWEEP_EP" --workers "$W" --out results/sweep
for p in oracle random; do
  "$PG" evaluate --policy "$p" --episodes 50 --workers "$W" --out "results/$p.json"
done
for p in pretrained grasp; do
  "$PG" evaluate --policy "$p" --episodes "$EP" --workers "$W" --out "results/$p.json"
done
# learning curves need the training logs of a pipeline run (RUN=its --out-dir)
RUN=${RUN:-runs/pipeline-v2}
if [[ -d "$RUN/logs/grasp" ]]; then
  "$PG" curves --eval pretrained=results/pretrained.json --eval grasp=results/grasp.json \
    --run "$RUN/logs/grasp" --out docs/fig3ab_grasp_training.png \
    --push-run "$RUN/logs/push" --push-out docs/fig3c_push_training.png
fi
"$PG" benchmark --out results/benchmark.json
"$PG" latency --decisions 30 --out results/latency.json
"$PG" explain --policy full --seed 1000007 --out docs/fig4_decisions.png
"$PG" explain --policy grasp --seed 1000003 --steps 1,10,20 --out docs/decision_grasp.png
"$PG" demo --seed 1000007 --out docs/demo
cp results/table-pile/table.png docs/table.png
for suite in dense packed challenging; do
  cp "results/table-$suite/table.png" "docs/table-$suite.png"
done
cp results/sweep/sweep.png docs/sweep.png
