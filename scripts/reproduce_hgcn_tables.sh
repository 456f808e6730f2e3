#!/usr/bin/env bash
# Reproduces the HGCN paper's comparisons on SIMULATED grasp data (taxel simulate): Table III
# (HGCN with hypergraphs A-E, Tac+Pos), Table IV (HGCN A, GCN and FNN with Tac, Pos and Tac+Pos)
# and Table V (time per epoch and peak memory of each model, beside the PyTorch reference when
# python3-torch is installed). Every configuration trains with 3 seeds, two runs at a time (one
# per core); Table V is measured afterwards, one run at a time. Every run resumes where it
# stopped, so the script can be interrupted and started again. Writes runs/hgcn_tables/results.md.
#   ./scripts/reproduce_hgcn_tables.sh [epochs=20] [fnn_epochs=4] [seeds=3]
# Environment: TRIALS (grasps per object, default 20) and FRAMES (per grasp, default 20: frames of
# one grasp are nearly the same, so more grasps of fewer frames), TAXEL_SHARED_DIR (the hand's
# kinematics).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
epochs="${1:-20}" fnn_epochs="${2:-4}" seeds="${3:-3}"
"$root/scripts/install_deps.sh"
"$root/scripts/build.sh" > /dev/null
taxel="$root/build/cli/taxel"
runs="$root/runs/hgcn_tables"
data="$runs/data"
mkdir -p "$runs"
start=$(date +%s)
# The data set, and the two shipped models' runs (seed 0), as the main job makes them.
"$root/scripts/train_hand_models.sh"

jobs=()
for s in $(seq 0 $((seeds - 1))); do
  for model in hgcn_A_tacpos hgcn_B_tacpos hgcn_C_tacpos hgcn_D_tacpos hgcn_E_tacpos hgcn_A_tac hgcn_A_pos \
               gcn_tac gcn_pos gcn_tacpos; do
    jobs+=("$taxel train $root/models/$model.pbtxt --data $data --epochs $epochs --seed $s -o $runs/$model/seed$s")
  done
done
printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} sh -c '{} > /dev/null'
# The FNN (145 M weights, 2.3 GB of training state) one at a time, on both cores, at batch 128:
# its Adam step moves 4.6 GB, so fewer, larger steps.
for s in $(seq 0 $((seeds - 1))); do
  for model in fnn_tac fnn_pos fnn_tacpos; do
    "$taxel" train "$root/models/$model.pbtxt" --data "$data" --epochs "$fnn_epochs" --seed "$s" --threads 2 \
      --batch-size 128 -o "$runs/$model/seed$s" > /dev/null
  done
done
taxel_seconds=$(( $(date +%s) - start ))

# Table V: time per epoch and peak memory, measured one run at a time (nothing else running)
# for 2 epochs of seed 0, in taxel and then in the PyTorch reference (when python3-torch is
# installed), at the same batch size and thread count, on the same data.
cost="$runs/cost"
torch_dir="$runs/pytorch"
mkdir -p "$cost" "$torch_dir"
have_torch=0
/usr/bin/python3 -c "import torch" 2> /dev/null && have_torch=1
for spec in hgcn_A:tacpos hgcn_B:tacpos hgcn_C:tacpos hgcn_D:tacpos hgcn_E:tacpos hgcn_A:tac hgcn_A:pos \
            gcn:tac gcn:pos gcn:tacpos fnn:tac fnn:pos fnn:tacpos; do
  net="${spec%%:*}" features="${spec##*:}" model="${spec%%:*}_${spec##*:}"
  batch=32 threads=1 partial=()
  if [ "$net" = fnn ]; then batch=128 threads=2 partial=(--max-frames 640); fi
  [ -s "$cost/$model/summary.json" ] || "$taxel" train "$root/models/$model.pbtxt" --data "$data" --epochs 2 \
    --seed 0 --batch-size "$batch" --threads "$threads" -o "$cost/$model" --restart > /dev/null
  if [ "$have_torch" = 1 ] && [ ! -s "$torch_dir/$model.json" ]; then
    /usr/bin/python3 "$root/bench/pytorch_hgcn_training.py" --model "$net" --features "$features" --data "$data" \
      --batch "$batch" --threads "$threads" --epochs 1 "${partial[@]}" --malloc tuned > "$torch_dir/$model.json"
  fi
done
/usr/bin/python3 "$root/scripts/summarize_hgcn_tables.py" "$runs" --taxel-seconds "$taxel_seconds" > "$runs/results.md"
cat "$runs/results.md"
