#!/usr/bin/env bash
# Prints SHA-256 hashes of what taxel computes, so that a refactor can show the same bits out:
# the scores (predictions .json) of every shipped spiking model on both EvTouch test splits, the
# golden HGCN case, and the final weights of three 2-epoch training runs (TactileSGNet, SGCN with
# tdBN at batch 16 on 2 threads, HGCN A on a small simulated data set). Run it on two builds and
# diff the outputs. Expects a built taxel (scripts/build.sh) and the reference folder.
#   ./scripts/behaviour_hashes.sh [TAXEL] > hashes.txt
# Scratch files go to build/behaviour_hashes/.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
taxel="${1:-$root/build/cli/taxel}"
shared="${TAXEL_SHARED_DIR:-$root/../shared}"
work="$root/build/behaviour_hashes"
rm -rf "$work" && mkdir -p "$work"

# Unpacked EvTouch sets; the same folder for both builds. Made absolute: the predictions name
# each sample's file, so a relative path would change every hash.
[ -n "${DATA:-}" ] || "$root/scripts/unpack_data.sh"
data="$(cd "${DATA:-$root/build/data}" && pwd)"
hash() { sha256sum "$1" | cut -c1-16; }
# A predictions file without its timings (and the model's path): what was computed, not how fast.
scores_hash() {
  python3 -c 'import json, sys; d = json.load(open(sys.argv[1]))
for k in ("ms_per_sample", "samples_per_second", "seconds", "model"): d.pop(k, None)
print(json.dumps(d, sort_keys=True))' "$1" | sha256sum | cut -c1-16
}

for pair in tactile_sgnet_objects:Ev-Objects sgcn_nobn_objects:Ev-Objects sgcn_objects:Ev-Objects \
            sgcn_subtract_objects:Ev-Objects tactile_sgnet_containers:Ev-Containers \
            sgcn_nobn_containers:Ev-Containers sgcn_containers:Ev-Containers sgcn_plif_containers:Ev-Containers \
            two_branch_objects:Ev-Objects two_branch_containers:Ev-Containers; do
  model="${pair%%:*}" set="${pair##*:}"
  for mode in batch stream; do
    "$taxel" run "$root/models/$model.pbtxt" "$data/$set/test" --mode "$mode" -j 2 -p "$work/$model.$mode.json" >/dev/null
    echo "scores $model $set $mode $(scores_hash "$work/$model.$mode.json")"
  done
done

golden="$shared/golden/hgcn_22patches"
"$taxel" run "$root/models/hgcn_A_tacpos.pbtxt" --weights "$golden/weights.safetensors.gz" \
  "$golden/input_x.npy" "$golden/input_joints.npy" -p "$work/hgcn_golden.csv" >/dev/null
echo "scores hgcn_A_tacpos golden $(hash "$work/hgcn_golden.csv")"

"$taxel" train "$root/models/tactile_sgnet_objects.pbtxt" --data "$data/Ev-Objects" --epochs 2 --seed 0 \
  -o "$work/train_sgnet" --restart >/dev/null
echo "train tactile_sgnet_objects 2 epochs $(hash "$work/train_sgnet/final.safetensors")"
"$taxel" train "$root/models/sgcn_objects.pbtxt" --data "$data/Ev-Objects" --epochs 2 --seed 0 --batch-size 16 \
  --threads 2 -o "$work/train_sgcn" --restart >/dev/null
echo "train sgcn_objects tdbn b16 2 threads 2 epochs $(hash "$work/train_sgcn/final.safetensors")"
"$taxel" simulate "$work/grasps" --seed 0 --trials-per-object 4 --frames 10 \
  --kinematics "$shared/sensors/allegro_hand_v4_right.json" >/dev/null
"$taxel" train "$root/models/hgcn_A_tacpos.pbtxt" --data "$work/grasps" --epochs 2 --seed 0 \
  -o "$work/train_hgcn" --restart >/dev/null
echo "train hgcn_A_tacpos 2 epochs $(hash "$work/train_hgcn/final.safetensors")"
