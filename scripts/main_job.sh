#!/usr/bin/env bash
# The main job: set up, build the command-line tool, unpack both EvTouch data sets, compile the
# eight spiking models in models/ and run each over its data set's test split (accuracy,
# throughput, confusion matrix); then train the hand models on simulated grasps and run and time
# them, time an untrained HGCN at batch 16, and check the HGCN plan against the PyTorch golden
# case (failing on a mismatch). Ends with a summary. Writes into build/ and runs/ only (and the
# hand models' trained weights beside their model files, which git ignores).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
start=$(date +%s)
"$root/scripts/install_deps.sh"
TAXEL_BUILD_TARGETS=taxel "$root/scripts/build.sh"
taxel="$root/build/cli/taxel"
data="$root/build/data"
"$root/scripts/unpack_data.sh"
summary=() skipped=()
log="$root/build/main_job.log"
: > "$log"
# Runs a command, shows its output and keeps it for the summary.
record() { "$@" | tee "$log.last"; cat "$log.last" >> "$log"; }
per_sample() { sed -n 's/^per sample (p50): \([0-9.]* ms\).*/\1/p' "$log.last"; }
# The models' weights were trained by `taxel train` (see docs/training.md).
for pair in tactile_sgnet_objects:Ev-Objects sgcn_nobn_objects:Ev-Objects sgcn_objects:Ev-Objects \
            tactile_sgnet_containers:Ev-Containers sgcn_nobn_containers:Ev-Containers sgcn_containers:Ev-Containers \
            two_branch_objects:Ev-Objects two_branch_containers:Ev-Containers; do
  model="${pair%%:*}" set="${pair##*:}"
  echo "== $model on $set"
  "$taxel" compile "$root/models/$model.pbtxt" -o "$root/build/$model.plan" -v
  record "$taxel" run "$root/build/$model.plan" "$data/$set/test" -p "$root/build/$model.predictions.csv"
  summary+=("$model on $set test: $(sed -n 's/^accuracy: //p' "$log.last"), $(sed -n 's/^throughput: .*(\(.*\))$/\1/p' "$log.last")")
done

# The hand models (static: one tactile frame of 384 taxels plus 16 joint angles per sample),
# trained by taxel train on SIMULATED grasps (a few minutes; their weights are not committed),
# then run over the simulated test grasps.
shared="${TAXEL_SHARED_DIR:-$root/../shared}"
kinematics="$shared/sensors/allegro_hand_v4_right.json"
if [ -f "$kinematics" ]; then
  "$root/scripts/train_hand_models.sh"
  for model in hgcn_A_tacpos_sim gcn_tacpos_sim; do
    echo "== $model on the simulated test grasps"
    "$taxel" compile "$root/models/$model.pbtxt" -o "$root/build/$model.plan" -v
    record "$taxel" run "$root/build/$model.plan" "$root/runs/hand/data/test" -p "$root/build/$model.predictions.csv"
    exact="$(sed -n 's/^exact-match accuracy (every output right): \([0-9.]*%\).*/\1/p' "$log.last")"
    record "$taxel" bench "$root/build/$model.plan" -b 1 -n 200
    summary+=("$model on simulated test grasps: exact match $exact, $(per_sample) per frame (p50)")
  done
else
  skipped+=("the hand models: $kinematics not found (set TAXEL_SHARED_DIR to the folder with sensors/)")
fi
# Seeded, untrained weights (taxel init) for another hypergraph configuration, timed at batch 16.
echo "== hgcn_D_tacpos (seeded weights, untrained)"
"$taxel" init "$root/models/hgcn_D_tacpos.pbtxt" --seed 0 -o "$root/build/hgcn_D_tacpos.safetensors" --force
"$taxel" compile "$root/models/hgcn_D_tacpos.pbtxt" --weights "$root/build/hgcn_D_tacpos.safetensors" \
  -o "$root/build/hgcn_D_tacpos.plan" -v
record "$taxel" bench "$root/build/hgcn_D_tacpos.plan" -b 16 -n 50
summary+=("hgcn_D_tacpos (untrained) at batch 16: $(per_sample) per frame (p50)")
golden="$shared/golden/hgcn_22patches"
if [ -f "$golden/weights.safetensors.gz" ]; then
  echo "== HGCN with the PyTorch reference's weights and inputs ($golden)"
  "$taxel" compile "$root/models/hgcn_A_tacpos.pbtxt" --weights "$golden/weights.safetensors.gz" -o "$root/build/hgcn_golden.plan"
  record "$taxel" run "$root/build/hgcn_golden.plan" "$golden/input_x.npy" "$golden/input_joints.npy" \
    -p "$root/build/hgcn_golden.csv" --expect "$golden/expected_output.npy"
  summary+=("HGCN plan against the PyTorch golden case: $(sed -n 's/^scores match .*: //p' "$log.last")")
else
  skipped+=("the HGCN golden check: $golden not found (set TAXEL_SHARED_DIR)")
fi
rm -f "$log.last"
echo
echo "== summary ($(( $(date +%s) - start )) s; outputs in build/ and runs/hand/, the full log in $log)"
for line in "${summary[@]}"; do echo "  $line"; done
for line in "${skipped[@]}"; do echo "  skipped $line"; done
