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
