#!/usr/bin/env bash
# Train everything from scratch with `pushgrasp pipeline` (collect → pretrain → train grasp
# → train push, and the VPG baselines beside them with --vpg-steps), timed, then the push
# teacher's grasp-label agent (≈ 30 min more), then copy the weights + model cards into the
# package. The shipped weights:
#   EVAL=0 CAMERA=0 scripts/train_all.sh --episodes 150 --epochs 8 --grasps 1500 --pushes 800 \
#       --push-episodes 150 --vpg-steps 8400          # ≈ 45 min on a 2-core CPU
# (run v8 trained VPG to 8000 actions, then on to 8400 from its checkpoints: docs/training.md)
# Every stage trains under randomised physics (SimConfig.randomize_physics) on the mixture of
# pile, dense, packed and tight scenes.
#   EVAL=20 scripts/train_all.sh ...   # also evaluate pretrained and grasp on 20 pile test seeds
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
EVAL=${EVAL:-0}
OUT=${OUT:-runs/pipeline}
"$PY" -m pushgrasp.cli pipeline --out-dir "$OUT" --eval-episodes "$EVAL" "$@"
# The shipped push agent: the lookahead teacher's grasp label, fitted against the pipeline's
# frozen grasp agent (docs/training.md, "The grasp label"); it replaces the pipeline's push RL
# output ($OUT/push-rl.safetensors keeps that one).
if [[ -f "$OUT"/push.safetensors && "${TEACHER:-1}" == 1 ]]; then
  mv "$OUT"/push.safetensors "$OUT"/push-rl.safetensors
  mv "$OUT"/push.json "$OUT"/push-rl.json
  "$PY" -m pushgrasp.cli train push-teacher --grasp-weights "$OUT"/grasp_for_push.safetensors \
    --label shape-clusters:300 --label shape-clusters:400:800300 --label mixture:100 \
    --label packed:60 --mixture 0.1,0.15,0.25,0.25,0.25,0 --set label=grasp --epochs 40 \
    --run-dir "$OUT"/push-teacher --out "$OUT"/push.safetensors
fi
if [[ "${SHIP:-1}" == 1 ]]; then
  cp "$OUT"/pretrained.safetensors "$OUT"/pretrained.json src/pushgrasp/weights/
  cp "$OUT"/grasp.safetensors "$OUT"/grasp.json src/pushgrasp/weights/
  if [[ -f "$OUT"/push.safetensors ]]; then
    cp "$OUT"/push.safetensors "$OUT"/push.json "$OUT"/grasp_for_push.safetensors \
       "$OUT"/grasp_for_push.json src/pushgrasp/weights/
  fi
  for v in vpg vpg-grasp-only; do
    if [[ -f "$OUT/$v.safetensors" ]]; then cp "$OUT/$v.safetensors" "$OUT/$v.json" src/pushgrasp/weights/; fi
  done
  echo "shipped weights into src/pushgrasp/weights/"
fi

# The camera path's agents (grasp-camera, full-camera): the same pipeline on the noisy simulated
# depth camera, shipped under the -camera names (CAMERA=0 to skip; ≈ 31 min here with other jobs
# sharing the cores).
if [[ "${CAMERA:-1}" == 1 ]]; then
  COUT=${COUT:-runs/pipeline-camera}
  "$PY" -m pushgrasp.cli pipeline --out-dir "$COUT" --data "$COUT/oracle.npz" --episodes 150 \
    --epochs 8 --grasps 1500 --pushes 800 --push-episodes 150 --camera projected-noisy
  if [[ "${SHIP:-1}" == 1 ]]; then
    cp "$COUT"/grasp.safetensors src/pushgrasp/weights/grasp-camera.safetensors
    cp "$COUT"/grasp.json src/pushgrasp/weights/grasp-camera.json
    cp "$COUT"/push.safetensors src/pushgrasp/weights/push-camera.safetensors
    cp "$COUT"/push.json src/pushgrasp/weights/push-camera.json
    echo "shipped grasp-camera and push-camera"
  fi
fi
