#!/usr/bin/env bash
# The search for hexagonal grid units (issue 15), resumable: one Hydra multirun over the levers of configs/lever/
# (configs/hparams_search/hex.yaml: each lever trained for the same wall time on one core, as many jobs at once as cores),
# then every job exported, evaluated and scored by scripts/experiment.sh (TRAIN=0), then one table.
#
#   scripts/search.sh DATASET_DIR [HYDRA_OVERRIDE ...]
#   scripts/search.sh data/demo lever=relu_lstm,windows seed=1      # some levers, another seed
#
# The sweep's directory is runs/search/hex unless hydra.sweep.dir=... is given; its jobs are LEVER-sSEED. A rerun
# trains its jobs again; SKIP_TRAIN=1 skips the multirun and only scores (stages already done are skipped). Each job
# is scored on whole trajectories (JOB/report/) and on their consecutive SCORE_WINDOW-step windows, each from the
# true pose before it (JOB/report-w20/). The table, sorted by the objective (the units in gridstats' strict grid
# class on the windows: above all three nulls, six clean peaks), is written to SWEEP_DIR/table.md. Environment: as
# scripts/experiment.sh (N_SCORE, SHUFFLES, BIN), SKIP_TRAIN, and SCORE_WINDOW (default 20).
set -euo pipefail

if [[ $# -lt 1 || "$1" == -h || "$1" == --help ]]; then
  sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
data=$1
shift
here=$(cd "$(dirname "$0")" && pwd)
BIN=${BIN:-$(dirname "$(command -v slgcm-train || echo .venv/bin/slgcm-train)")}
export BIN
SCORE_WINDOW=${SCORE_WINDOW:-20}
if [[ ! -f "$data/manifest.json" ]]; then
  echo "search.sh: error: expected a trajgen dataset (manifest.json) in $data, got none; run trajgen generate first" >&2
  exit 2
fi
sweep=runs/search/hex
preset=(experiment=fast)  # the levers are changes against fast, unless another preset is named
for a in "$@"; do
  [[ "$a" == hydra.sweep.dir=* ]] && sweep=${a#hydra.sweep.dir=}
  [[ "$a" == experiment=* ]] && preset=()
done

if [[ "${SKIP_TRAIN:-0}" != 1 ]]; then
  printf '\n== search: training (%s)\n' "$sweep"
  # one core per job: the launcher runs two at once
  OMP_NUM_THREADS=1 "$BIN/slgcm-train" -m hparams_search=hex "${preset[@]}" data.root="$data" "$@"
fi

for job in "$sweep"/*/; do
  job=${job%/}
  [[ -f "$job/checkpoints/last.ckpt" ]] || { echo "search.sh: $job has no checkpoint; skipped" >&2; continue; }
  # every job is scored twice: on whole trajectories (report/) and on the 20-step windows of the same trajectories
  # (report-w20/, the objective's), each window started from the true pose, so that drift in path integration
  # does not blur the maps of one lever more than another's (docs/results.md, the search)
  printf '\n== search: scoring %s on whole trajectories\n' "$job"
  TRAIN=0 "$here/experiment.sh" "$data" "$job"
  printf '\n== search: scoring %s on %s-step windows\n' "$job" "$SCORE_WINDOW"
  TRAIN=0 WINDOW_STEPS=$SCORE_WINDOW "$here/experiment.sh" "$data" "$job"
done
"$BIN/python" "$here/results_table.py" --search "$SCORE_WINDOW" "$sweep"/*/ > "$sweep/table.md.tmp"
mv "$sweep/table.md.tmp" "$sweep/table.md"
printf '\n== search: the table (%s/table.md)\n' "$sweep"
cat "$sweep/table.md"
