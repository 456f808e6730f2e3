#!/usr/bin/env bash
# Builds a chosen subset of the tests with AddressSanitizer and UndefinedBehaviorSanitizer (with
# float-cast-overflow; any report fails the run) in build-sanitize/, and runs it: the file
# parsers and writers, the model importer and validator, the plan format and checker, the
# executor's kernels and streams, and the fuzz regression and seed corpora (npy, safetensors,
# plans, model text -> compile -> run, training states, frames folders, run folders). The whole suite under the sanitizers
# would take CI past 20 minutes on 2 cores. Extra arguments go to cmake.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build-sanitize"
"$root/scripts/install_deps.sh"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DTAXEL_SANITIZE=address,undefined \
  -DTAXEL_BUILD_BENCH=OFF -DTAXEL_PYTHON=OFF -DTAXEL_INSTALL=OFF "$@" >/dev/null
tests=(support_tests ir_tests plan_tests executor_tests)
fuzz=(npy safetensors plan model training_state frames_folder run_folder)
targets=("${tests[@]}")
for f in "${fuzz[@]}"; do targets+=("fuzz_${f}_replay"); done
log="$build/build.log"
if ! cmake --build "$build" -j "$(nproc)" --target "${targets[@]}" >"$log" 2>&1; then
  tail -40 "$log"
  exit 1
fi
# Leak checking needs ptrace, which containers often forbid; leaks are not what this run looks for.
export ASAN_OPTIONS="detect_leaks=0:abort_on_error=1" UBSAN_OPTIONS="print_stacktrace=1"
for t in "${tests[@]}"; do
  echo "== $t (address, undefined)"
  (cd "$build" && "tests/$t" --gtest_brief=1)
done
for f in "${fuzz[@]}"; do
  echo "== fuzz corpus: $f (address, undefined)"
  "$build/fuzz/fuzz_${f}_replay" "$root/fuzz/regressions/$f" "$root/fuzz/corpus/$f" | tail -1
done
echo "sanitized subset passed"
