#!/usr/bin/env bash
# Every result in the README, from the shipped weights, on test seeds (1 000 000 onwards):
# Table 1 on all five suites (pile, dense, packed and tight scene families on EPISODES test
# seeds each, challenging: 2 episodes per arrangement), the physics robustness table, the pushes
# per tight cluster kind, the camera robustness rows, the τ sweeps, simulator speed and decision
# latency, the camera examples and the pictures. The README's figures were made with
# EPISODES=20 (Table 1), PHYSICS_EPISODES=6 (robustness) and PUSH_EPISODES=10 (pushes per cluster
# kind), about 1.5 hours on a 2-core CPU.
# The validation figures behind the design decisions: scripts/validate.sh.
#   EPISODES=20 PHYSICS_EPISODES=6 PUSH_EPISODES=10 scripts/reproduce.sh   # the README's figures
#   scripts/reproduce.sh                                    # 100 episodes a row (much longer)
# Results go to results/, pictures to docs/. A table that is stopped keeps its finished rows
# (results/table-SUITE/rows/) and continues where it was with the same command (--resume).
set -euo pipefail
cd "$(dirname "$0")/.."
PG=${PG:-.venv/bin/pushgrasp}
PY=${PY:-.venv/bin/python}
EP=${EPISODES:-100}
SWEEP_EP=${SWEEP_EPISODES:-50}
W=${WORKERS:-2}
ROWS=oracle-free,vpg-grasp-only,vpg,grasp-paper,pretrained,grasp,full-0.7,full-0.7-first,grasp-objects,full-objects-0.7

for suite in pile dense packed tight; do
  "$PG" table --suite "$suite" --episodes "$EP" --rows "$ROWS" --workers "$W" \
    --out "results/table-$suite" --cards --resume
done
"$PG" table --suite challenging --episodes 24 --rows "$ROWS" --workers "$W" \
  --out results/table-challenging --cards --resume
# The object suites (docs/objects.md; shipped box-trained weights): 20 shapes and 20 held-out
# novel episodes, 3 per VPG case (33).
OBJ_ROWS=full-0.7,full-0.7-first,grasp,vpg,vpg-grasp-only,grasp-objects,full-objects-0.7,vpg-objects,vpg-grasp-only-objects
for suite in shapes novel-heldout; do
  "$PG" table --suite "$suite" --episodes "${OBJECT_EPISODES:-20}" --rows "$OBJ_ROWS" \
    --workers "$W" --out "results/table-$suite" --resume
done
"$PG" table --suite vpg-cases --episodes 33 --rows "$OBJ_ROWS" --workers "$W" \
  --out results/table-vpg-cases --resume
EPISODES=${PHYSICS_EPISODES:-$EP} WORKERS=$W scripts/physics_robustness.sh
"$PY" scripts/pushes_per_kind.py --episodes "${PUSH_EPISODES:-$EP}" --out results/pushes-tight-default.json
"$PY" scripts/pushes_per_kind.py --episodes "${PUSH_EPISODES:-$EP}" \
  --sim gripper.finger_friction=0.5 --sim block_friction=0.5 --out results/pushes-tight-mu0.5.json
for p in full grasp; do  # the issue's μ = 0.5 targets on dense piles too
  "$PG" evaluate --policy $p --family dense --episodes "${PHYSICS_EPISODES:-$EP}" --workers "$W" \
    --sim gripper.finger_friction=0.5 --sim block_friction=0.5 --out "results/physics/$p-dense-mu0.5.json"
done
"$PY" scripts/physics_table.py results/physics > results/physics/table.md
mkdir -p results/robustness
for suite in packed pile; do
  for cam in projected projected-noisy; do
    "$PG" evaluate --policy full --threshold 0.7 --family "$suite" --camera "$cam" --episodes "$EP" \
      --workers "$W" --out "results/robustness/full-$suite-$cam.json"
  done
  for cam in exact projected projected-noisy; do
    "$PG" evaluate --policy full-camera --threshold 0.7 --family "$suite" --camera "$cam" \
      --episodes "$EP" --workers "$W" --out "results/robustness/full-camera-$suite-$cam.json"
  done
done
"$PG" render-depth --family packed --seed 1000002 --out-dir examples/camera
"$PG" render-depth --family packed --seed 1000002 --tilt 30 --out-dir examples/camera-tilted
"$PG" act --depth examples/camera/depth.png --intrinsics examples/camera/K.json \
  --camera-pose examples/camera/T.json --out examples/camera/decision.json --picture docs/act_decision.png
for suite in pile packed; do
  "$PG" sweep --thresholds 0.5,0.6,0.7,0.8,0.9 --episodes "$SWEEP_EP" --workers "$W" \
    --family "$suite" --out "results/sweep-$suite"
done
# learning curves of the shipped agents, from their training logs exported to results/training/
"$PG" curves --eval pretrained=results/table-pile/rows/pretrained.json \
  --eval grasp=results/table-pile/rows/grasp.json \
  --run results/training/grasp_rl_v8.json --out docs/fig3ab_grasp_training.png \
  --push-run results/training/push_rl_v8_history.json --push-out docs/fig3c_push_training.png
"$PG" benchmark --out results/benchmark.json
"$PG" latency --decisions 30 --out results/latency.json
for f in pile dense packed tight shapes novel novel-heldout; do
  "$PG" scenes --family "$f" --out "docs/scenes/family_$f.png"
done
"$PG" explain --policy full --family packed --seed 1000002 --out docs/fig4_decisions.png
"$PG" explain --policy grasp --scene grid_3x3 --out docs/decision_grasp.png
"$PG" demo --seed 1000007 --family packed --out docs/demo
for suite in pile dense packed tight challenging; do
  cp "results/table-$suite/table.png" "docs/table-$suite.png"
done
for suite in pile packed; do cp "results/sweep-$suite/sweep.png" "docs/sweep-$suite.png"; done
