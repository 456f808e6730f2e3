#!/usr/bin/env bash
# The SGCN paper's Tables 5 and 4 as Slurm job arrays, both EvTouch sets, with the held-out
# protocol (--validation 0.125: 2 training samples per class choose the epoch):
#   Table 5: 8 window-stride configurations without tdBN, batch 1, 5 seeds, 100 epochs;
#   Table 4: window 5 stride 3 (the paper's repeats) and 5-2, with tdBN, batch 16, 5 seeds;
#   TactileSGNet, the baseline, as its model file is, 5 seeds.
# Submitting again sends only the runs not finished (a cancelled or timed-out task resumes from
# its last epoch). `collect` writes each sweep's summary.md and prints them.
#   scripts/paper_sweeps_slurm.sh submit [OUT] [sbatch options for taxel sweep...]
#   scripts/paper_sweeps_slurm.sh status|collect [OUT]
# OUT (default runs/paper) must be on a filesystem every node mounts. Needs SLURM_CONF or a
# configured cluster; scripts/slurm_test_cluster.sh starts a one-node one on this machine.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
action="${1:-}"
out="${2:-$root/runs/paper}"
shift $(( $# >= 2 ? 2 : $# ))
taxel="${TAXEL:-$root/build/cli/taxel}"
data="${TAXEL_DATA:-$root/build/data}"
seeds="${SEEDS:-5}" epochs="${EPOCHS:-100}"

sweeps() {  # name model-set tdbn batch configs
  for set in objects containers; do
    echo "table5_$set sgcn_$set off 1 2-2,3-3,4-2,4-3,4-4,5-2,5-3,5-5"
    echo "table4_$set sgcn_$set on 16 5-3,5-2"
    echo "sgnet_$set tactile_sgnet_$set off 1 model"
  done
}

case "$action" in
  submit)
    [ -x "$taxel" ] || "$root/scripts/build.sh" > /dev/null
    [ -d "$data/Ev-Objects" ] || "$root/scripts/unpack_data.sh"
    sweeps | while read -r name model bn batch configs; do
      set_dir="Ev-Objects"
      [[ "$name" == *containers ]] && set_dir="Ev-Containers"
      "$taxel" sweep "$root/models/$model.pbtxt" --data "$data/$set_dir" --configs "$configs" --tdbn "$bn" \
        --batch-size "$batch" --validation 0.125 --epochs "$epochs" --seeds "$seeds" \
        -o "$out/$name" --backend slurm "$@"
    done
    ;;
  status)
    sweeps | while read -r name _; do echo "== $name"; "$taxel" sweep status "$out/$name" | tail -1; done
    ;;
  collect)
    sweeps | while read -r name _; do
      echo "== $name"
      "$taxel" sweep collect "$out/$name" | sed -n '/^| window-stride/,$p'
    done
    ;;
  *)
    echo "usage: $0 submit|status|collect [OUT] [taxel sweep options]" >&2
    exit 2
    ;;
esac
