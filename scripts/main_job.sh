#!/usr/bin/env bash
# The main job: set up, build, compile the models in models/ and run them over the EvTouch
# test split, printing accuracy and throughput.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/install_deps.sh"
"$root/scripts/build.sh"
taxel="$root/build/cli/taxel"
data="$root/build/data"
"$root/scripts/unpack_data.sh"
# The models' weights were trained by `taxel train` (see the README's Training section).
for pair in tactile_sgnet_objects:Ev-Objects sgcn_nobn_objects:Ev-Objects sgcn_objects:Ev-Objects \
            tactile_sgnet_containers:Ev-Containers sgcn_nobn_containers:Ev-Containers sgcn_containers:Ev-Containers; do
  model="${pair%%:*}" set="${pair##*:}"
  echo "== $model on $set"
  "$taxel" compile "$root/models/$model.pbtxt" -o "$root/build/$model.plan" -v
  "$taxel" run "$root/build/$model.plan" "$data/$set/test" -p "$root/build/$model.predictions.csv"
done

# The hand models (static: one tactile frame of 384 taxels plus 16 joint angles per sample).
# They are untrained: seeded weights from `taxel init`, kept out of git (the FNN's are 581 MB).
shared="${TAXEL_SHARED_DIR:-$root/../shared}"
for model in hgcn_A_tacpos hgcn_D_tacpos gcn_tacpos; do
  echo "== $model (seeded weights, untrained)"
  "$taxel" init "$root/models/$model.pbtxt" --seed 0 -o "$root/build/$model.safetensors" --force
  "$taxel" compile "$root/models/$model.pbtxt" --weights "$root/build/$model.safetensors" -o "$root/build/$model.plan" -v
  "$taxel" bench "$root/build/$model.plan" -b 1 -n 200
  "$taxel" bench "$root/build/$model.plan" -b 16 -n 50
done
golden="$shared/golden/hgcn_22patches"
if [ -f "$golden/weights.safetensors.gz" ]; then
  echo "== HGCN with the PyTorch reference's weights and inputs ($golden)"
  "$taxel" compile "$root/models/hgcn_A_tacpos.pbtxt" --weights "$golden/weights.safetensors.gz" -o "$root/build/hgcn_golden.plan"
  "$taxel" run "$root/build/hgcn_golden.plan" "$golden/input_x.npy" "$golden/input_joints.npy" -p "$root/build/hgcn_golden.csv"
  cat "$root/build/hgcn_golden.csv"
else
  echo "== skipping the HGCN reference check: $golden not found (set TAXEL_SHARED_DIR)"
fi
