#!/usr/bin/env bash
# Reproduce the shipped 2F-85 aperture head (plugins/franka_2f85/gripper_head_2f85.safetensors):
# 20 rendered scenes (seeds 100-119; 480x360, 640x480 and 320x240; dark and textured grippers,
# some with an occluding pole), then `tcidm train gripper-head` with a scene-wise validation split.
#   bench/train_gripper_head.sh [DATA_DIR]      (about 15 min on 2 cores, mostly rendering)
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-tcidm_out/gripper_head_data}
for seed in $(seq 100 119); do
  if   [ "$seed" -lt 112 ]; then size=480x360
  elif [ "$seed" -lt 116 ]; then size=640x480
  else size=320x240; fi
  texture=dark; [ $((seed % 3)) -eq 2 ] && texture=textured
  occluder=(); [ $((seed % 4)) -eq 3 ] && occluder=(--occluder)
  [ -f "$data/s$seed/ground_truth.npz" ] && continue
  ./run tcidm render --seed "$seed" --size "$size" --texture "$texture" "${occluder[@]}" \
    --out "$data/s$seed"
done
./run tcidm train gripper-head --bundles "$data" --out plugins/franka_2f85/gripper_head_2f85.safetensors \
  --plot tcidm_out/gripper_head_loss.png
