#!/usr/bin/env bash
# The README's robustness table: the full system (τ = 0.7), the grasp agent, VPG and VPG
# grasp-only from the shipped weights, on test seeds, at contact friction μ ∈ {0.5, 0.8, 1.0, 1.5}
# (every contact: fingers, blocks and table) and at block mass ×0.5 and ×2 (density 250 and
# 1000 kg/m³ at the default friction), and with the fingers closing at 0.2 m/s instead of 0.8
# (finger damping 100 N·s/m), on pile, packed and tight scenes; then the table.
#   EPISODES=6 scripts/physics_robustness.sh      # the README's figures (6 episodes a cell)
# A cell already in results/physics/ is kept (delete the file to rerun it).
set -euo pipefail
cd "$(dirname "$0")/.."
PG=${PG:-.venv/bin/pushgrasp}
EP=${EPISODES:-10}
W=${WORKERS:-2}
OUT=results/physics
mkdir -p "$OUT"
settings=("mu0.5:gripper.finger_friction=0.5 block_friction=0.5"
          "mu0.8:gripper.finger_friction=0.8 block_friction=0.8"
          "mu1.0:gripper.finger_friction=1.0 block_friction=1.0"
          "mu1.5:gripper.finger_friction=1.5 block_friction=1.5"
          "mass0.5:block_density=250"
          "mass2:block_density=1000"
          "close0.8:gripper.finger_damping=25")
for suite in ${SUITES:-pile packed tight}; do
  for entry in "${settings[@]}"; do
    name=${entry%%:*}
    sims=()
    for kv in ${entry#*:}; do sims+=(--sim "$kv"); done
    for policy in ${POLICIES:-full grasp vpg vpg-grasp-only}; do
      f="$OUT/$policy-$suite-$name.json"
      [[ -f "$f" ]] && continue
      "$PG" evaluate --policy "$policy" --family "$suite" --episodes "$EP" --workers "$W" \
        "${sims[@]}" --out "$f"
    done
  done
done
"${PY:-.venv/bin/python}" scripts/physics_table.py "$OUT" > "$OUT/table.md"
cat "$OUT/table.md"
