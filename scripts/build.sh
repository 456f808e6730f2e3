#!/usr/bin/env bash
# Configures and builds taxel in ./build (Release). Extra arguments go to cmake's configure step;
# TAXEL_BUILD_TARGETS (e.g. "taxel") builds only those targets instead of everything.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cmake -S "$root" -B "$root/build" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
targets=()
for target in ${TAXEL_BUILD_TARGETS:-}; do targets+=(--target "$target"); done
cmake --build "$root/build" -j "$(nproc)" "${targets[@]}"
