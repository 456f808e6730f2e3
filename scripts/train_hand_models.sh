#!/usr/bin/env bash
# Trains the hand models that models/hgcn_A_tacpos_sim.pbtxt and gcn_tacpos_sim.pbtxt name
# (their weights are not committed): simulates the grasp data set of the hand tables into
# runs/hand/data if it is not there (scripts/hand_tables.sh uses the same), trains seed 0 for 20
# epochs into runs/hand/shipped/<model>, and copies the final weights beside the model files.
# Expects a built taxel (scripts/build.sh).
#   ./scripts/train_hand_models.sh
# Environment: TRIALS (default 20), FRAMES (default 20), TAXEL_SHARED_DIR (the hand's kinematics).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
trials="${TRIALS:-20}" frames="${FRAMES:-20}"
shared="${TAXEL_SHARED_DIR:-$root/../shared}"
taxel="$root/build/cli/taxel"
runs="$root/runs/hand"
data="$runs/data"
mkdir -p "$runs"
if [ ! -f "$data/dataset.json" ]; then
  "$taxel" simulate "$data" --seed 0 --trials-per-object "$trials" --frames "$frames" \
    --kinematics "$shared/sensors/allegro_hand_v4_right.json"
fi
for model in hgcn_A_tacpos gcn_tacpos; do
  "$taxel" train "$root/models/$model.pbtxt" --data "$data" --epochs 20 --seed 0 -o "$runs/shipped/$model" > /dev/null
  cp "$runs/shipped/$model/final.safetensors" "$root/models/${model}_sim.safetensors.tmp"
  mv "$root/models/${model}_sim.safetensors.tmp" "$root/models/${model}_sim.safetensors"
  echo "$model: trained weights in models/${model}_sim.safetensors ($(sed -n 's/^description: "final checkpoint: \(.*\)"$/\1/p' "$runs/shipped/$model/final.pbtxt"))"
done
