#!/usr/bin/env bash
# Unpacks the EvTouch zips from the shared folder into build/data (once).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
shared="${TAXEL_SHARED_DIR:-$root/../shared}"
data="$root/build/data"
for set in Ev-Objects Ev-Containers; do
  if [ ! -d "$data/$set/test" ]; then
    if [ ! -f "$shared/data/$set.zip" ]; then
      echo "unpack_data: $shared/data/$set.zip not found; set TAXEL_SHARED_DIR to the folder holding data/" >&2
      exit 1
    fi
    mkdir -p "$data"
    (cd "$data" && cmake -E tar xf "$shared/data/$set.zip")
  fi
done
