#!/usr/bin/env bash
# The main job: set up, build, compile the models in models/ and run them over the EvTouch
# test split, printing accuracy and throughput.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
shared="${TAXEL_SHARED_DIR:-$root/../shared}"
for needed in "$shared/data/Ev-Objects.zip" "$shared/golden/sgnet_objects_mst_k3/weights.safetensors"; do
  if [ ! -f "$needed" ]; then
    echo "main_job: $needed not found; set TAXEL_SHARED_DIR to the folder holding data/ and golden/" >&2
    exit 1
  fi
done
"$root/scripts/install_deps.sh"
"$root/scripts/build.sh"
taxel="$root/build/cli/taxel"
data="$root/build/data"
if [ ! -d "$data/Ev-Objects/test" ]; then
  mkdir -p "$data"
  (cd "$data" && cmake -E tar xf "$shared/data/Ev-Objects.zip")
fi
# The models' weights are the golden cases' (random until trained weights ship).
for pair in tactile_sgnet_objects:sgnet_objects_mst_k3 sgcn_objects:sgcn_objects_mst_k3_w5s2_tdbn; do
  model="${pair%%:*}" golden="${pair##*:}"
  echo "== $model"
  "$taxel" compile "$root/models/$model.pbtxt" --weights "$shared/golden/$golden/weights.safetensors" \
    -o "$root/build/$model.plan" -v
  "$taxel" run "$root/build/$model.plan" "$data/Ev-Objects/test" -p "$root/build/$model.predictions.csv"
done
