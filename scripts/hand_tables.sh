#!/usr/bin/env bash
# The HGCN paper's Tables III and IV on SIMULATED grasps (`taxel simulate --seed 0`, 8 objects x
# 20 grasps x 20 frames, split by grasp), as one `taxel sweep` per model, 3 seeds each, with an
# eighth of each label vector's training grasps held out to choose an epoch (--validation 0.125):
#   HGCN A and GCN with Tac+Pos (the two headline models) for the paper's 1001 epochs;
#   the other rows (HGCN B-E Tac+Pos, HGCN A and GCN with Tac or Pos) for 20 epochs;
#   the FNN rows for 4 epochs at batch 128 on 2 threads (their Adam step moves 4.6 GB).
# Every run resumes; submitting or running again trains only what is not finished.
#   scripts/hand_tables.sh run [OUT]                      # here, two runs at a time
#   scripts/hand_tables.sh submit [OUT] [sweep options]   # one Slurm job array per model
#   scripts/hand_tables.sh status|collect [OUT]
#   scripts/hand_tables.sh report [OUT]                   # Tables III-V beside the paper's (Markdown)
# OUT defaults to runs/hand (on a filesystem every node mounts, for Slurm). Environment: SEEDS,
# LONG_EPOCHS (1001), SHORT_EPOCHS (20), FNN_EPOCHS (4), TAXEL_SHARED_DIR (the hand's kinematics).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
action="${1:-}"
out="${2:-$root/runs/hand}"
shift $(( $# >= 2 ? 2 : $# ))
taxel="${TAXEL:-$root/build/cli/taxel}"
shared="${TAXEL_SHARED_DIR:-$root/../shared}"
seeds="${SEEDS:-3}" long="${LONG_EPOCHS:-1001}" short="${SHORT_EPOCHS:-20}" fnn="${FNN_EPOCHS:-4}"
data="$out/data"

sweeps() {  # model epochs batch threads; the short ones first, so that their tables come first
  for model in hgcn_B_tacpos hgcn_C_tacpos hgcn_D_tacpos hgcn_E_tacpos hgcn_A_tac hgcn_A_pos gcn_tac gcn_pos; do
    echo "$model $short 32 1"
  done
  for model in fnn_tac fnn_pos fnn_tacpos; do echo "$model $fnn 128 2"; done
  echo "hgcn_A_tacpos $long 32 1"
  echo "gcn_tacpos $long 32 1"
}

sweep() {  # model epochs batch threads [taxel sweep options...]
  local model="$1" epochs="$2" batch="$3" threads="$4"
  shift 4
  "$taxel" sweep "$root/models/$model.pbtxt" --data "$data" --configs model --seeds "$seeds" --epochs "$epochs" \
    --batch-size "$batch" --threads "$threads" --validation 0.125 -o "$out/$model" "$@"
}

case "$action" in
  run|submit)
    [ -x "$taxel" ] || "$root/scripts/build.sh" > /dev/null
    if [ ! -f "$data/dataset.json" ]; then
      "$taxel" simulate "$data" --seed 0 --trials-per-object 20 --frames 20 \
        --kinematics "$shared/sensors/allegro_hand_v4_right.json"
    fi
    sweeps | while read -r model epochs batch threads; do
      if [ "$action" = run ]; then
        jobs=2
        [ "$threads" = 2 ] && jobs=1
        sweep "$model" "$epochs" "$batch" "$threads" -j "$jobs" | tail -1
      else
        sweep "$model" "$epochs" "$batch" "$threads" --backend slurm "$@"
      fi
    done
    ;;
  status)
    sweeps | while read -r model _; do echo "== $model"; "$taxel" sweep status "$out/$model" | tail -1; done
    ;;
  collect)  # each sweep's summary.md is written; here one table of all of them (a header once)
    header=1
    sweeps | while read -r model _; do
      [ -f "$out/$model/sweep.json" ] || continue
      table="$("$taxel" sweep collect "$out/$model" 2> /dev/null)" || { echo "$model: no finished run yet"; continue; }
      if [ "$header" = 1 ]; then echo "$table" | grep -A1 '^| model |'; header=0; fi
      echo "$table" | grep "^| $model |"
    done
    ;;
  report)
    /usr/bin/python3 "$root/scripts/hand_tables_report.py" "$out"
    ;;
  *)
    echo "usage: $0 run|submit|status|collect|report [OUT] [taxel sweep options]" >&2
    exit 2
    ;;
esac
