#!/usr/bin/env bash
# Installs dependencies, builds, and runs every test. TAXEL_SHARED_DIR overrides ../shared.
# Extra arguments go to ctest (e.g. `scripts/test.sh -R Cli` runs only the tests whose names
# contain Cli).
# After ctest's summary it says how many tests were skipped and why; the exit status is ctest's.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/install_deps.sh"
"$root/scripts/build.sh"
cd "$root/build"

output="$(mktemp)"
trap 'rm -f "$output"' EXIT
status=0
ctest --output-on-failure -j "$(nproc)" "$@" | tee "$output" || status=$?

# ctest lists "NN - name (Skipped)" under "The following tests did not run:".
skipped="$(awk '/^The following tests did not run:/ { listed = 1; next }
                listed && /\(Skipped\)$/ { n++ }
                END { print n + 0 }' "$output")"
if [ "$skipped" -gt 0 ]; then
  # The reference folder as the tests see it: the environment, else the configured default.
  shared="${TAXEL_SHARED_DIR:-}"
  [ -n "$shared" ] || shared="$(sed -n 's/^TAXEL_SHARED_DIR:PATH=//p' CMakeCache.txt 2>/dev/null || true)"
  [ -n "$shared" ] || shared="$root/../shared"
  shown="$(realpath -m "$shared")"
  # Each skipped test's reason is the line after GoogleTest's "file:line: Skipped".
  reasons="$(awk '/: Skipped$/ { if ((getline line) > 0) print line }' Testing/Temporary/LastTest.log 2>/dev/null || true)"
  reference=0
  if [ -n "$reasons" ]; then
    reference="$(grep -cF -e "$shared" -e "$shown" <<<"$reasons" || true)"
  fi
  echo
  if [ ! -d "$shared" ]; then
    echo "note: $skipped tests did not run (skipped); there is no reference folder at $shown" \
         "(set TAXEL_SHARED_DIR to where the golden cases and EvTouch zips are):"
  else
    echo "note: $skipped tests did not run (skipped):"
  fi
  if [ -n "$reasons" ]; then
    if [ "$reference" -eq 1 ]; then
      echo "  1 test: needs reference files under $shown that are not there"
    elif [ "$reference" -gt 1 ]; then
      echo "  $reference tests: need reference files under $shown that are not there"
    fi
    # The other reasons, one line each with how many tests gave it (opt-in checks and the like).
    grep -vF -e "$shared" -e "$shown" <<<"$reasons" | sort | uniq -c |
      awk '{ n = $1; sub(/^ *[0-9]+ /, ""); printf "  %d %s: %s\n", n, n == 1 ? "test" : "tests", $0 }' || true
  else
    echo "  their reasons are in $root/build/Testing/Temporary/LastTest.log"
  fi
fi
exit "$status"
