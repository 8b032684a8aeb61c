#!/usr/bin/env bash
# Reproduce the shipped 2F-85 aperture head (plugins/franka_2f85/gripper_head_2f85.safetensors):
# 80 rendered scenes, never the demo's, the tests' or the benchmarks' seeds (benchmarks draw from
# 10000 up):
# - 40 demo scenes: seeds 100-119 as the demo renders them, seeds 200-219 with --vary-aperture
#   (a close in the air, an open dwell at the place); 480x360, 640x480 and 320x240; dark and
#   textured grippers, some with an occluding pole;
# - 40 randomized scenes (`--scene randomized`: cameras, lights, textures, distractors, occluders,
#   gripper looks and sizes drawn by seed): seeds 5000-5039, the odd ones with --vary-aperture.
# Then `tcidm train gripper-head`: three members (seeds 0, 1, 2), each with its own scene-wise
# validation split.
#   bench/train_gripper_head.sh [DATA_DIR] [JOBS] [OUT]   (about 50 min on 2 cores, mostly rendering)
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-tcidm_out/gripper_head_data}
jobs=${2:-2}
out=${3:-plugins/franka_2f85/gripper_head_2f85.safetensors}
render() {  # name, then `tcidm render` arguments
  local name=$1; shift
  [ -f "$data/$name/ground_truth.npz" ] && return 0
  ./run tcidm render "$@" --out "$data/$name" > /dev/null
}
pids=()
for seed in $(seq 100 119) $(seq 200 219) $(seq 5000 5039); do
  if [ "$seed" -ge 5000 ]; then
    extra=(); [ $((seed % 2)) -eq 1 ] && extra=(--vary-aperture)
    render "r$seed" --scene randomized --seed "$seed" "${extra[@]}" &
  else
    k=$((seed % 100))
    if   [ "$k" -lt 12 ]; then size=480x360
    elif [ "$k" -lt 16 ]; then size=640x480
    else size=320x240; fi
    texture=dark; [ $((seed % 3)) -eq 2 ] && texture=textured
    extra=(); [ $((seed % 4)) -eq 3 ] && extra=(--occluder)
    name=s$seed
    if [ "$seed" -ge 200 ]; then extra+=(--vary-aperture); name=v$seed; fi
    render "$name" --seed "$seed" --size "$size" --texture "$texture" "${extra[@]}" &
  fi
  pids+=($!)
  if [ "${#pids[@]}" -ge "$jobs" ]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
done
wait
./run tcidm train gripper-head --bundles "$data" --out "$out" \
  --plot tcidm_out/gripper_head_loss.png
