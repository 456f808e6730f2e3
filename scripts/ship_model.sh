#!/usr/bin/env bash
# Puts a training run's best checkpoint weights beside a hand-written model file in models/:
#   ./scripts/ship_model.sh runs/sgnet_objects/seed4 tactile_sgnet_objects "seed 4, batch 1"
# copies RUN/best.safetensors to models/NAME.safetensors, points the model's weights_file at it
# and records the checkpoint's epoch and test accuracy (and the note) in its description.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
run="$1" name="$2" note="${3:-}"
model="$root/models/$name.pbtxt"
[ -f "$run/best.pbtxt" ] || { echo "ship_model: $run/best.pbtxt not found" >&2; exit 1; }
[ -f "$model" ] || { echo "ship_model: $model not found" >&2; exit 1; }
recorded=$(sed -n 's/^description: "best checkpoint: \(.*\)"$/\1/p' "$run/best.pbtxt")
[ -n "$recorded" ] || { echo "ship_model: $run/best.pbtxt has no checkpoint description" >&2; exit 1; }
cp "$run/best.safetensors" "$root/models/$name.safetensors.tmp"
mv "$root/models/$name.safetensors.tmp" "$root/models/$name.safetensors"
description="trained by taxel train (${note:+$note, }$recorded)"
tmp="$model.tmp"
grep -v '^description: ' "$model" | sed "s|^weights_file: .*|weights_file: \"$name.safetensors\"\ndescription: \"$description\"|" > "$tmp"
mv "$tmp" "$model"
echo "$name: $description"
