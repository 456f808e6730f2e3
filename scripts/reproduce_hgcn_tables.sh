#!/usr/bin/env bash
# Reproduces the HGCN paper's comparisons on SIMULATED grasp data (taxel simulate): Tables III
# and IV through scripts/hand_tables.sh (one `taxel sweep` per model, 3 seeds, two runs at a
# time here), then Table V (time per epoch and peak memory of each model, beside the PyTorch
# reference when python3-torch is installed), measured one run at a time. Every run resumes
# where it stopped, so the script can be interrupted and started again. Writes
# runs/hand/results.md. With a Slurm cluster, `scripts/hand_tables.sh submit` trains the same
# runs as job arrays; this script then finds them done.
#   ./scripts/reproduce_hgcn_tables.sh
# Environment: as scripts/hand_tables.sh (SEEDS, LONG_EPOCHS, SHORT_EPOCHS, FNN_EPOCHS,
# TAXEL_SHARED_DIR).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/install_deps.sh"
"$root/scripts/build.sh" > /dev/null
taxel="$root/build/cli/taxel"
runs="$root/runs/hand"
data="$runs/data"
start=$(date +%s)
"$root/scripts/hand_tables.sh" run "$runs"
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
{
  "$root/scripts/hand_tables.sh" collect "$runs"
  echo
  /usr/bin/python3 "$root/scripts/summarize_hgcn_tables.py" "$runs" --taxel-seconds "$taxel_seconds"
} > "$runs/results.md"
cat "$runs/results.md"
