#!/usr/bin/env bash
# The main job: set up, build, unpack both EvTouch data sets, compile the eight spiking models in
# models/ and run each over its data set's test split (accuracy, throughput, confusion matrix);
# then train the hand models on simulated grasps and run and time them, time an untrained HGCN at
# batch 16 and check the HGCN plan against the PyTorch golden case (the README's Quick start).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/install_deps.sh"
"$root/scripts/build.sh"
taxel="$root/build/cli/taxel"
data="$root/build/data"
"$root/scripts/unpack_data.sh"
# The models' weights were trained by `taxel train` (see the README's Training section).
for pair in tactile_sgnet_objects:Ev-Objects sgcn_nobn_objects:Ev-Objects sgcn_objects:Ev-Objects \
            tactile_sgnet_containers:Ev-Containers sgcn_nobn_containers:Ev-Containers sgcn_containers:Ev-Containers \
            two_branch_objects:Ev-Objects two_branch_containers:Ev-Containers; do
  model="${pair%%:*}" set="${pair##*:}"
  echo "== $model on $set"
  "$taxel" compile "$root/models/$model.pbtxt" -o "$root/build/$model.plan" -v
  "$taxel" run "$root/build/$model.plan" "$data/$set/test" -p "$root/build/$model.predictions.csv"
done

# The hand models (static: one tactile frame of 384 taxels plus 16 joint angles per sample),
# trained by taxel train on SIMULATED grasps (about 2 minutes; their weights are not committed),
# then run over the simulated test grasps.
shared="${TAXEL_SHARED_DIR:-$root/../shared}"
kinematics="$shared/sensors/allegro_hand_v4_right.json"
if [ -f "$kinematics" ]; then
  "$root/scripts/train_hand_models.sh"
  for model in hgcn_A_tacpos_sim gcn_tacpos_sim; do
    echo "== $model on the simulated test grasps"
    "$taxel" compile "$root/models/$model.pbtxt" -o "$root/build/$model.plan" -v
    "$taxel" run "$root/build/$model.plan" "$root/runs/hand/data/test" -p "$root/build/$model.predictions.csv"
    "$taxel" bench "$root/build/$model.plan" -b 1 -n 200
  done
else
  echo "== skipping the hand models: $kinematics not found (set TAXEL_SHARED_DIR)"
fi
# Seeded, untrained weights (taxel init) for another hypergraph configuration, timed at batch 16.
echo "== hgcn_D_tacpos (seeded weights, untrained)"
"$taxel" init "$root/models/hgcn_D_tacpos.pbtxt" --seed 0 -o "$root/build/hgcn_D_tacpos.safetensors" --force
"$taxel" compile "$root/models/hgcn_D_tacpos.pbtxt" --weights "$root/build/hgcn_D_tacpos.safetensors" \
  -o "$root/build/hgcn_D_tacpos.plan" -v
"$taxel" bench "$root/build/hgcn_D_tacpos.plan" -b 16 -n 50
golden="$shared/golden/hgcn_22patches"
if [ -f "$golden/weights.safetensors.gz" ]; then
  echo "== HGCN with the PyTorch reference's weights and inputs ($golden)"
  "$taxel" compile "$root/models/hgcn_A_tacpos.pbtxt" --weights "$golden/weights.safetensors.gz" -o "$root/build/hgcn_golden.plan"
  "$taxel" run "$root/build/hgcn_golden.plan" "$golden/input_x.npy" "$golden/input_joints.npy" -p "$root/build/hgcn_golden.csv"
  cat "$root/build/hgcn_golden.csv"
else
  echo "== skipping the HGCN reference check: $golden not found (set TAXEL_SHARED_DIR)"
fi
