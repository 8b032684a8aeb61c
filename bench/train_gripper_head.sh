#!/usr/bin/env bash
# Reproduce the shipped 2F-85 aperture head (plugins/franka_2f85/gripper_head_2f85.safetensors):
# 40 rendered scenes: seeds 100-119 as the demo renders them, seeds 200-219 with --vary-aperture
# (a close in the air, an open dwell at the place); 480x360, 640x480 and 320x240; dark and
# textured grippers, some with an occluding pole. Then `tcidm train gripper-head`: three members
# (seeds 0, 1, 2), each with its own scene-wise validation split.
#   bench/train_gripper_head.sh [DATA_DIR]      (about 40 min on 2 cores, mostly rendering)
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-tcidm_out/gripper_head_data}
for seed in $(seq 100 119) $(seq 200 219); do
  k=$((seed % 100))
  if   [ "$k" -lt 12 ]; then size=480x360
  elif [ "$k" -lt 16 ]; then size=640x480
  else size=320x240; fi
  texture=dark; [ $((seed % 3)) -eq 2 ] && texture=textured
  extra=(); [ $((seed % 4)) -eq 3 ] && extra=(--occluder)
  name=s$seed
  if [ "$seed" -ge 200 ]; then extra+=(--vary-aperture); name=v$seed; fi
  [ -f "$data/$name/ground_truth.npz" ] && continue
  ./run tcidm render --seed "$seed" --size "$size" --texture "$texture" "${extra[@]}" \
    --out "$data/$name"
done
./run tcidm train gripper-head --bundles "$data" --out plugins/franka_2f85/gripper_head_2f85.safetensors \
  --plot tcidm_out/gripper_head_loss.png
