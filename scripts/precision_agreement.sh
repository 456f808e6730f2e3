#!/usr/bin/env bash
# Every shipped spiking model compiled with bf16 and with int8 weights, calibrated against its f32
# plan on its EvTouch test split: a markdown table of both accuracies and the prediction agreement.
#   ./scripts/precision_agreement.sh [TAXEL] > table.md
# Expects a built taxel and the unpacked data (scripts/unpack_data.sh; DATA overrides build/data).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
taxel="${1:-$root/build/cli/taxel}"
data="${DATA:-$root/build/data}"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
echo "| model | test split | precision | accuracy f32 (%) | accuracy (%) | agreement (%) | largest score difference |"
echo "|---|---|---|---|---|---|---|"
for model in tactile_sgnet_objects sgcn_objects sgcn_nobn_objects sgcn_subtract_objects two_branch_objects \
             tactile_sgnet_containers sgcn_containers sgcn_nobn_containers sgcn_plif_containers two_branch_containers; do
  set_dir=Ev-Objects
  [[ "$model" == *containers ]] && set_dir=Ev-Containers
  for precision in bf16 int8; do
    line="$("$taxel" compile "$root/models/$model.pbtxt" --precision "$precision" -o "$scratch/p.plan" \
            --calibrate "$data/$set_dir" | grep '^calibration')"
    # calibration on DIR (N samples): accuracy f32 A%, P B%; predictions agree on C%; largest score difference D
    read -r f32 low agree diff < <(sed -E 's/.*f32 ([0-9.]+)%, [^ ]+ ([0-9.]+)%; predictions agree on ([0-9.]+)%; largest score difference (.*)/\1 \2 \3 \4/' <<< "$line")
    echo "| $model | $set_dir test | $precision | $f32 | $low | $agree | $diff |"
  done
done
