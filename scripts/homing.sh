#!/usr/bin/env bash
# The homing results of issue 18 (docs/results.md, "Homing"), resumable: export folders for trained runs of
# scripts/experiment.sh (one per training seed), then `gridnav home` over all of them with every probe.
#
#   scripts/homing.sh OUT_DIR RUN_DIR... [-- GRIDNAV_HOME_OPTION ...]
#
# Each RUN_DIR needs checkpoints/last.ckpt, an activations file (acts.h5, else acts-w20.h5: the readout's training
# pairs) and its score table (report/scores.parquet, else report-w20/scores.parquet: the lesions). The folders go
# to OUT_DIR/in/NAME (step.pt, untrained.pt, links to the two files), the run to OUT_DIR. Environment: JOBS (2)
# conditions at once, TRIALS (100) per condition, BIN as scripts/experiment.sh.
set -euo pipefail
if [[ $# -lt 2 || "$1" == -h || "$1" == --help ]]; then
  sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
out=$1
shift
runs=()
while [[ $# -gt 0 && "$1" != "--" ]]; do runs+=("$1"); shift; done
[[ "${1:-}" == "--" ]] && shift
BIN=${BIN:-$(dirname "$(command -v gridnav || echo .venv/bin/gridnav)")}
folders=()
for run in "${runs[@]}"; do
  name=$(basename "$run")
  dir=$out/in/$name
  mkdir -p "$dir"
  ckpt=$run/checkpoints/last.ckpt
  acts=$run/acts.h5; [[ -f $acts ]] || acts=$run/acts-w20.h5
  scores=$run/report/scores.parquet; [[ -f $scores ]] || scores=$run/report-w20/scores.parquet
  for f in "$acts" "$scores"; do
    [[ -f $f ]] || { echo "homing.sh: expected $f (run scripts/experiment.sh on $run first), got none" >&2; exit 2; }
  done
  [[ -f $dir/step.pt ]] || "$BIN/slgcm-export" "$ckpt" --step-function "$dir/step.pt" > /dev/null
  [[ -f $dir/untrained.pt ]] || "$BIN/slgcm-export" "$ckpt" --untrained --step-function "$dir/untrained.pt" > /dev/null
  ln -sf "$(realpath "$acts")" "$dir/acts.h5"
  ln -sf "$(realpath "$scores")" "$dir/scores.parquet"
  folders+=("$dir")
done
OMP_NUM_THREADS=1 "$BIN/gridnav" home "${folders[@]}" --out "$out" --outbound 5,10,20,40 --noise 0,1,3 \
  --trials "${TRIALS:-100}" --probes fake_goal,lesion_top,lesion_random --workers "${JOBS:-2}" "$@"
