#!/usr/bin/env bash
# Installs taxel from a build tree into a fresh prefix, then uses it as an outside project would:
# examples/ built with find_package(taxel) and, separately, with pkg-config; the installed CLI
# and Python module. Their results must equal the in-tree build's.
#   outside_project_test.sh BUILD_DIR SOURCE_DIR PYTHON
set -euo pipefail
build="$1" source="$2" python="$3"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
fail() { echo "FAIL: $*" >&2; exit 1; }

cmake --install "$build" --prefix "$prefix" > "$work/install.log"

# Public headers must not pull in the compiler's dependencies.
if grep -rlE '#include [<"](google/protobuf|cs\.h|suitesparse|Eigen)' "$prefix/include"; then
  fail "installed headers include protobuf, SuiteSparse or Eigen"
fi

# Every installed header is whole on its own: it compiles alone against the install (so no
# internal header is missing from the package).
for header in $(cd "$prefix/include/taxel" && find . -name '*.h' | sort); do
  echo "#include \"${header#./}\"" | g++ -std=c++17 -fsyntax-only -I "$prefix/include/taxel" -x c++ - \
    2> "$work/header.log" || { cat "$work/header.log"; fail "installed header ${header#./} does not compile alone"; }
done

# The executor's package files name no compiler dependency: find_package(taxel COMPONENTS executor)
# works without protobuf, SuiteSparse or Eigen installed.
if grep -liE 'protobuf|cxsparse|eigen' "$prefix"/lib/cmake/taxel/taxelExecutorTargets*.cmake; then
  fail "the executor component's targets depend on protobuf, SuiteSparse or Eigen"
fi

version="$("$build/cli/taxel" --version | awk '{print $2}')"
[ "$("$prefix/bin/taxel" --version | awk '{print $2}')" = "$version" ] || fail "installed CLI version"

# The outside CMake project: compile a shipped model, run its control loop on a sample.
cmake -S "$source/examples" -B "$work/examples" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release \
  > "$work/configure.log" || { cat "$work/configure.log"; fail "configuring examples/ against the install"; }
cmake --build "$work/examples" -j 2 > "$work/build.log" || { cat "$work/build.log"; fail "building examples/"; }
"$work/examples/compile_plan" "$source/models/sgcn_objects.pbtxt" "$work/sgcn.plan" | grep -q "taxel compile $version" \
  || fail "the plan's producer does not name taxel $version"

# A sample, and the expected final class from the installed Python module.
site="$(dirname "$(find "$prefix" -name __init__.py -path "*/taxel/*" | head -1)")"
site="$(dirname "$site")"
expected_class="$(PYTHONPATH="$site" "$python" - "$work" <<'PY'
import sys, numpy as np, taxel
work = sys.argv[1]
plan = taxel.load(work + "/sgcn.plan")
spec = plan.inputs[0]
rng = np.random.default_rng(0)
x = (rng.random((spec["taxels"], spec["channels"], spec["time_bins"])) < 0.05).astype(np.float32)
np.save(work + "/sample.npy", x)
assert taxel.__file__.startswith(work), taxel.__file__  # the installed module, not the build tree's
print(int(plan.run(x).predictions[0]))
PY
)"

"$build/examples/control_loop" "$work/sgcn.plan" "$work/sample.npy" > "$work/in_tree.txt"
"$work/examples/control_loop" "$work/sgcn.plan" "$work/sample.npy" > "$work/outside.txt"
cmp -s "$work/in_tree.txt" "$work/outside.txt" || fail "outside control_loop differs from the in-tree one"
tail -1 "$work/outside.txt" | grep -q "class $expected_class " || fail "control_loop's class is not $expected_class"

# pkg-config: the executor alone, with a plain compiler command.
pc_dir="$(dirname "$(find "$prefix" -name taxel.pc | head -1)")"
flags="$(PKG_CONFIG_PATH="$pc_dir" pkg-config --cflags --libs taxel)"
[ "$(PKG_CONFIG_PATH="$pc_dir" pkg-config --modversion taxel)" = "$version" ] || fail "pkg-config version"
# shellcheck disable=SC2086
g++ -O2 "$source/examples/control_loop.cc" -o "$work/control_loop_pc" $flags || fail "building with pkg-config"
"$work/control_loop_pc" "$work/sgcn.plan" "$work/sample.npy" > "$work/pkgconfig.txt"
cmp -s "$work/in_tree.txt" "$work/pkgconfig.txt" || fail "pkg-config control_loop differs"
echo "installed taxel $version: CMake package, pkg-config, CLI and Python module work from $prefix"
