#!/usr/bin/env bash
# Installs dependencies, builds, and runs every test. TAXEL_SHARED_DIR overrides ../shared.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/install_deps.sh"
"$root/scripts/build.sh"
cd "$root/build"
ctest --output-on-failure -j "$(nproc)"
