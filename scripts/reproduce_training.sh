#!/usr/bin/env bash
# Reproduces the training results in the README: TactileSGNet and SGCN (window 5, stride 2, with
# and without tdBN) over 5 seeds on Ev-Objects and Ev-Containers, then the SGCN paper's Table 1
# sweep (8 window-stride configurations, with and without tdBN, 1 seed) on both data sets. Runs
# two trainings at a time (one per core). Every run resumes where it stopped, so the script can be
# interrupted and started again. Writes runs/results.md.
#   ./scripts/reproduce_training.sh [seeds=5] [epochs=100]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seeds="${1:-5}" epochs="${2:-100}"
"$root/scripts/install_deps.sh"
"$root/scripts/build.sh" > /dev/null
taxel="$root/build/cli/taxel"
data="$root/build/data"
"$root/scripts/unpack_data.sh"
runs="$root/runs"
mkdir -p "$runs"
cd "$runs"
jobs=()
for pair in objects:Ev-Objects containers:Ev-Containers; do
  name="${pair%%:*}" set="${pair##*:}"
  for ((s = 0; s < seeds; s++)); do
    jobs+=("$taxel train $root/models/tactile_sgnet_$name.pbtxt --data $data/$set --epochs $epochs --seed $s -o sgnet_$name/seed$s")
    for bn in off on; do
      jobs+=("$taxel sweep $root/models/sgcn_$name.pbtxt --data $data/$set --configs 5-2 --tdbn $bn --seed $s --seeds 1 --epochs $epochs -j 1 -o sweep_$name")
    done
    # tdBN with the statistics of 16 samples instead of one.
    jobs+=("$taxel sweep $root/models/sgcn_$name.pbtxt --data $data/$set --configs 5-2 --tdbn on --seed $s --seeds 1 --batch-size 16 --epochs $epochs -j 1 -o sweep_${name}_batch16")
  done
  for config in 2-2 3-3 4-2 4-3 4-4 5-3 5-5; do
    jobs+=("$taxel sweep $root/models/sgcn_$name.pbtxt --data $data/$set --configs $config --tdbn on,off --seeds 1 --epochs $epochs -j 1 -o sweep_$name")
  done
done
printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} sh -c '{} > /dev/null'

# One table: best-epoch test accuracy, mean +- sample std over seeds.
{
  echo "| model | data set | best test accuracy, mean +- std (%) | per seed |"
  echo "|---|---|---|---|"
  for name in objects containers; do
    awk -F, -v name="$name" 'FNR == 1 { if (best != "") acc[++n] = best; best = 0; next }
      $6 > best { best = $6 }
      END { acc[++n] = best; for (i = 1; i <= n; i++) { s += 100 * acc[i]; q += 10000 * acc[i] ^ 2; list = list sprintf("%s%.2f", i > 1 ? ", " : "", 100 * acc[i]) }
            m = s / n; sd = n > 1 ? sqrt((q - n * m * m) / (n - 1)) : 0
            printf "| TactileSGNet | Ev-%s | %.2f +- %.2f | %s |\n", toupper(substr(name, 1, 1)) substr(name, 2), m, sd, list }' \
      sgnet_$name/seed*/metrics.csv
  done
} > results.md
for name in objects containers; do
  "$taxel" sweep "$root/models/sgcn_$name.pbtxt" --data "$data/Ev-${name^}" --seeds 1 --epochs "$epochs" -j 2 \
    -o "sweep_$name" > /dev/null  # every run is done: this only writes the Table 1 summary
  cp "sweep_$name/summary.md" "sweep_$name/summary_table1.md"
  "$taxel" sweep "$root/models/sgcn_$name.pbtxt" --data "$data/Ev-${name^}" --configs 5-2 --seeds "$seeds" \
    --epochs "$epochs" -j 2 -o "sweep_$name" > /dev/null  # and this the 5-seed one
  cp "sweep_$name/summary.md" "sweep_$name/summary_5-2.md"
  "$taxel" sweep "$root/models/sgcn_$name.pbtxt" --data "$data/Ev-${name^}" --configs 5-2 --tdbn on --seeds "$seeds" \
    --batch-size 16 --epochs "$epochs" -j 2 -o "sweep_${name}_batch16" > /dev/null
  { echo; echo "SGCN on Ev-${name^}, window 5 stride 2, $seeds seeds:"; echo; grep "^|" "sweep_$name/summary_5-2.md"
    echo; echo "SGCN with tdBN at batch 16 on Ev-${name^}, $seeds seeds:"; echo; grep "^|" "sweep_${name}_batch16/summary.md"
    echo; echo "SGCN on Ev-${name^}, Table 1 configurations, seed 0:"; echo; grep "^|" "sweep_$name/summary_table1.md"; } >> results.md
done
cat results.md
