#!/usr/bin/env bash
# Writes fuzz/corpus/plan/*.plan: the model seeds compiled so that every plan op kind is reached
# (spiking: temporal max-pool, graph conv, channel affine, LIF, linear in f32, bf16 and int8,
# spike rate, voting, concat; static: graph conv in each propagation form, fully connected in each
# precision, activation, feature max-pool, concat). Run after a format change.
#   fuzz/make_plan_seeds.sh [taxel]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
taxel="${1:-$here/../build/cli/taxel}"
models="$here/corpus/model" out="$here/corpus/plan"
mkdir -p "$out"
rm -f "$out"/*.plan
compile() {  # name model options...
  local name="$1" model="$2"
  shift 2
  "$taxel" compile "$models/$model.pbtxt" -o "$out/$name.plan" "$@" > /dev/null
}
compile spiking_tiny spiking_tiny
compile spiking_tiny_unfused spiking_tiny --no-fold-batch-norm --no-fuse-pool
compile spiking_tiny_int8 spiking_tiny --precision fc=int8
compile spiking_tiny_bf16 spiking_tiny --precision fc=bf16
compile spiking_voting spiking_voting --conv-order hops-on-outputs
compile spiking_branches spiking_branches --conv-order event-columns
compile spiking_cheb_conv spiking_cheb_conv
compile static_tiny static_tiny
compile static_tiny_unfused static_tiny --no-fuse-epilogue --propagation sparse --theta first
compile static_tiny_factored static_tiny --propagation factored
compile static_tiny_int8 static_tiny --precision fc=int8
compile static_tiny_bf16 static_tiny --precision fc=bf16 --propagation dense
ls -l "$out"
