#!/usr/bin/env bash
# Train everything from scratch with `pushgrasp pipeline` (collect → pretrain → train grasp
# → train push, and the VPG baselines beside them with --vpg-steps), timed, then copy the
# weights + model cards into the package. The shipped weights:
#   EVAL=0 scripts/train_all.sh --episodes 150 --epochs 8 --grasps 1500 --pushes 400 \
#       --push-episodes 100 --vpg-steps 7500          # ≈ 45 min on a 2-core CPU
#   EVAL=20 scripts/train_all.sh ...   # also evaluate pretrained and grasp on 20 pile test seeds
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
EVAL=${EVAL:-0}
OUT=${OUT:-runs/pipeline}
"$PY" -m pushgrasp.cli pipeline --out-dir "$OUT" --eval-episodes "$EVAL" "$@"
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
