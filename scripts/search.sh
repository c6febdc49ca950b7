#!/usr/bin/env bash
# The search for hexagonal grid units (issue 15), resumable: one Hydra multirun over the levers of configs/lever/
# (configs/hparams_search/hex.yaml: each lever trained for the same wall time on one core, two jobs at a time),
# then every job exported, evaluated and scored by scripts/experiment.sh (TRAIN=0), then one table.
#
#   scripts/search.sh DATASET_DIR [HYDRA_OVERRIDE ...]
#   scripts/search.sh data/demo lever=relu_lstm,windows seed=1      # some levers, another seed
#
# The sweep's directory is runs/search/hex unless hydra.sweep.dir=... is given; its jobs are LEVER-sSEED. A rerun
# trains its jobs again; SKIP_TRAIN=1 skips the multirun and only scores (stages already done are skipped). The table,
# sorted by the objective (the units in gridstats' strict grid class: above all three nulls, six clean peaks), is
# written to SWEEP_DIR/table.md. Environment: as scripts/experiment.sh (N_SCORE, SHUFFLES, BIN), and SKIP_TRAIN.
set -euo pipefail

if [[ $# -lt 1 || "$1" == -h || "$1" == --help ]]; then
  sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
data=$1
shift
here=$(cd "$(dirname "$0")" && pwd)
BIN=${BIN:-$(dirname "$(command -v slgcm-train || echo .venv/bin/slgcm-train)")}
export BIN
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
  # a job trained on windows is scored on windows of the same length (experiment.sh, WINDOW_STEPS)
  k=$("$BIN/python" -c 'import sys, yaml; print((yaml.safe_load(open(sys.argv[1]))["data"].get("window_steps") or ""))' \
      "$job/.hydra/config.yaml")
  printf '\n== search: scoring %s\n' "$job"
  TRAIN=0 WINDOW_STEPS=$k "$here/experiment.sh" "$data" "$job"
done
"$BIN/python" "$here/results_table.py" --search "$sweep"/*/ > "$sweep/table.md.tmp"
mv "$sweep/table.md.tmp" "$sweep/table.md"
printf '\n== search: the table (%s/table.md)\n' "$sweep"
cat "$sweep/table.md"
