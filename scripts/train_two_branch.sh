#!/usr/bin/env bash
# Trains the two-branch spiking model (models/two_branch_{objects,containers}.pbtxt) on both
# EvTouch sets over 5 seeds with the held-out protocol (2 samples per class of the training split
# choose the epoch), 100 epochs each, into runs/two_branch/<set>/seed<N>, then prints both
# protocols. It resumes: finished runs are skipped, an interrupted one continues from its last
# epoch. The two sets train side by side (one thread each); about 30 minutes on 2 cores.
#   ./scripts/train_two_branch.sh [SEEDS]     # default "0 1 2 3 4"
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
taxel="$root/build/cli/taxel"
seeds="${1:-0 1 2 3 4}"
"$root/scripts/unpack_data.sh"
train_set() {
  local set="$1" data="$2"
  for seed in $seeds; do
    local out="$root/runs/two_branch/$set/seed$seed"
    [ -f "$out/summary.json" ] && continue
    "$taxel" train "$root/models/two_branch_$set.pbtxt" --data "$root/build/data/$data" --shuffle \
      --validation 0.125 --seed "$seed" --epochs 100 -o "$out" > "$out.log" 2>&1 || {
      echo "two_branch $set seed $seed failed: see $out.log" >&2; return 1; }
  done
}
mkdir -p "$root/runs/two_branch/objects" "$root/runs/two_branch/containers"
train_set objects Ev-Objects & objects=$!
train_set containers Ev-Containers & containers=$!
wait "$objects" && wait "$containers"
python3 "$root/scripts/summarize_training.py" seeds "$root/runs/two_branch"
