#!/usr/bin/env bash
# A sweep through a real one-node Slurm (scripts/slurm_test_cluster.sh): 4 runs of a tiny model
# as one job array; one task cancelled mid-run with scancel; the sweep submitted again sends only
# the runs not finished; every run ends with the bytes a local sweep writes. Also the errors
# that must come before anything is submitted, and a task that cannot see the sweep folder.
# Stops every daemon it started. Exit 77 (skipped) without Slurm or root.
#   tests/slurm/slurm_sweep_test.sh TAXEL
set -uo pipefail
taxel="$(realpath "${1:?usage: $0 TAXEL}")"
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"

skip() { echo "slurm_sweep_test.sh: Skipped"; echo "$1"; exit 77; }
export PATH="$PATH:/usr/sbin:/sbin"
for tool in sbatch squeue scancel slurmctld slurmd munged; do
  command -v "$tool" >/dev/null || skip "no $tool: install slurm-wlm and munge (scripts/install_deps.sh does) to run the Slurm sweep test"
done
[ "$(id -u)" = 0 ] || skip "the one-node Slurm cluster needs root (slurmd runs as root)"

# A run killed before its trap (a ctest timeout) leaves its daemons: stop them first, by PID.
for stale in /tmp/taxel-slurm-test.*/cluster; do
  [ -d "$stale" ] && "$root/scripts/slurm_test_cluster.sh" stop "$stale" >/dev/null 2>&1 && rm -rf "$(dirname "$stale")"
done
work="$(mktemp -d /tmp/taxel-slurm-test.XXXXXX)"
chmod 755 "$work"  # munged, as the munge user, reaches its socket through it
cluster="$work/cluster"
cleanup() { "$root/scripts/slurm_test_cluster.sh" stop "$cluster" >/dev/null 2>&1; rm -rf "$work"; }
trap cleanup EXIT
trap 'exit 1' TERM INT
fail() { echo "FAIL: $*" >&2; exit 1; }

# Ports of their own, so that a Slurm already on this machine is left alone.
export TAXEL_SLURMCTLD_PORT=16817 TAXEL_SLURMD_PORT=16818
"$root/scripts/slurm_test_cluster.sh" start "$cluster" >/dev/null || fail "the test cluster did not start"
export SLURM_CONF="$cluster/slurm.conf"

cd "$work"
python3 "$here/make_tiny_evtouch.py" data 120 30
cat > tiny.pbtxt <<'MODEL'
ir_version: 1
name: "tiny"
num_classes: 3
sensor {
  num_taxels: 9
  edges { source: [0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 0]
          target: [1, 0, 2, 1, 3, 2, 4, 3, 5, 4, 6, 5, 7, 6, 8, 7, 0, 8] }
}
input { name: "events" taxels: 9 channels: 2 time_bins: 16 kind: BINARY_SPIKES }
layers { name: "compress" input: "events" temporal_max_pool { window: 2 stride: 2 } }
layers { name: "conv1" input: "compress" tag_conv { k: 2 in_channels: 2 out_channels: 4 normalization: SYMMETRIC } }
layers { name: "spike1" input: "conv1" lif { decay: 0.2 threshold: 0.5 reset: TO_ZERO } }
layers { name: "flatten" input: "spike1" flatten {} }
layers { name: "fc1" input: "flatten" linear { in_features: 36 out_features: 3 } }
layers { name: "spike2" input: "fc1" lif { decay: 0.2 threshold: 0.5 reset: TO_ZERO } }
layers { name: "rate" input: "spike2" spike_rate {} }
output: "rate"
MODEL
epochs=1500
sweep=(sweep tiny.pbtxt --data data --configs 2-2,4-2 --tdbn off --seeds 2 --epochs "$epochs" --lr 0.01)
runs=(w2s2-nobn-seed0 w2s2-nobn-seed1 w4s2-nobn-seed0 w4s2-nobn-seed1)

# Refused before anything is submitted or written: no sbatch; a folder holding another run.
out="$(PATH=/nonexistent "$taxel" "${sweep[@]}" -o nosbatch --backend slurm 2>&1)" && fail "no sbatch: accepted"
grep -q "sbatch: not found on PATH" <<<"$out" || fail "no sbatch: $out"
[ ! -e nosbatch ] || fail "no sbatch: the sweep folder was written"
mkdir -p other/w2s2-nobn-seed0 && echo '{"model": "something else"}' > other/w2s2-nobn-seed0/run.json
out="$("$taxel" "${sweep[@]}" -o other --backend slurm 2>&1)" && fail "another run's folder: accepted"
grep -q "a run of a different sweep" <<<"$out" || fail "another run's folder: $out"
[ ! -e other/slurm ] || fail "another run's folder: something was submitted"

# The sweep, as one job array of 4 tasks.
out="$("$taxel" "${sweep[@]}" -o sweep --backend slurm --throttle 2 2>&1)" || fail "submit: $out"
job="$(sed -n 's/^submitted job \([0-9]*\): 4 runs (tasks 0-3).*/\1/p' <<<"$out")"
[ -n "$job" ] || fail "submit: $out"

# A task that does not see the folder the submission wrote (another token stands for it).
out="$("$taxel" sweep task "$work/sweep" 0 --token 0123 2>&1)" && fail "wrong marker: accepted"
grep -q "must be on a filesystem every node mounts" <<<"$out" || fail "wrong marker: $out"

# Cancel task 0 once it is past epoch 50, before it finishes.
cancelled=0
for _ in $(seq 600); do
  lines="$({ wc -l < sweep/w2s2-nobn-seed0/metrics.csv; } 2>/dev/null || echo 0)"
  if [ "$lines" -gt 50 ]; then
    scancel "${job}_0" && cancelled=1
    break
  fi
  sleep 0.05
done
[ "$cancelled" = 1 ] || fail "task 0 never got past epoch 50"
for _ in $(seq 1200); do
  [ -z "$(squeue -h -j "$job" -o %i 2>/dev/null)" ] && break
  sleep 0.1
done
[ -z "$(squeue -h -j "$job" -o %i)" ] || fail "job $job did not end"
[ ! -e sweep/w2s2-nobn-seed0/summary.json ] || fail "task 0 finished before it was cancelled; make the runs longer"
status="$("$taxel" sweep status sweep)"
grep -qE "^0 +w2s2-nobn-seed0 +interrupted" <<<"$status" || fail "status after scancel: $status"
grep -q "3 done, 0 running, 0 failed, 1 interrupted" <<<"$status" || fail "status after scancel: $status"

# Submitted again: only the cancelled run goes, and resumes.
out="$("$taxel" "${sweep[@]}" -o sweep --backend slurm 2>&1)" || fail "resubmit: $out"
job2="$(sed -n 's/^submitted job \([0-9]*\): 1 runs (tasks 0).*/\1/p' <<<"$out")"
[ -n "$job2" ] || fail "resubmit: $out"
for _ in $(seq 1200); do
  [ -z "$(squeue -h -j "$job2" -o %i 2>/dev/null)" ] && break
  sleep 0.1
done
grep -q "resuming after epoch" sweep/slurm/"${job2}"_0.out 2>/dev/null ||
  grep -q "task 0: $epochs epochs" sweep/slurm/"${job2}"_0.out || fail "resubmitted task: $(cat sweep/slurm/"${job2}"_0.out)"
status="$("$taxel" sweep status sweep)"
grep -q "4 done, 0 running, 0 failed, 0 interrupted, 0 pending" <<<"$status" || fail "final status: $status"
out="$("$taxel" "${sweep[@]}" -o sweep --backend slurm 2>&1)" || fail "submit when done: $out"
grep -q "every run of the sweep in sweep is finished" <<<"$out" || fail "submit when done: $out"

# The same sweep on this machine: the same bytes, run by run.
"$taxel" "${sweep[@]}" -o local -j 2 >/dev/null || fail "local sweep"
for run in "${runs[@]}"; do
  cmp -s "local/$run/final.safetensors" "sweep/$run/final.safetensors" || fail "$run: final weights differ"
  cmp -s "local/$run/best.safetensors" "sweep/$run/best.safetensors" || fail "$run: best weights differ"
  diff <(cut -d, -f1-6 "local/$run/metrics.csv") <(cut -d, -f1-6 "sweep/$run/metrics.csv") >/dev/null ||
    fail "$run: metrics differ"
done
out="$("$taxel" sweep collect sweep 2>&1)" || fail "collect: $out"
grep -q "| 2-2 | no |" sweep/summary.md || fail "collect: $(cat sweep/summary.md)"

"$root/scripts/slurm_test_cluster.sh" stop "$cluster" || fail "stopping the cluster"
for pid_file in slurmctld.pid slurmd.pid munged.pid; do
  [ ! -e "$cluster/$pid_file" ] || fail "$pid_file left behind"
done
echo "slurm sweep: 4 runs, task 0 cancelled at epoch $((lines - 1)) and resumed; all bytes equal to a local sweep"
