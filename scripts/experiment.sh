#!/usr/bin/env bash
# One slgcm experiment, end to end and resumable: train -> export -> evaluate -> score and report.
#
#   scripts/experiment.sh DATASET_DIR RUN_DIR [HYDRA_OVERRIDE ...]
#
# Every stage is a plain call of a package's CLI (printed before it runs), so each can be run by hand. A stage is
# skipped when its output is newer than its input, and training continues from RUN_DIR/checkpoints/last.ckpt when
# one exists, so an interrupted or repeated call picks up where it stopped. Environment:
#   N_SCORE   eval trajectories exported and scored (default 1000; also the untrained-network snapshot's size)
#   SHUFFLES  circular-shift shuffles per unit for the null thresholds (default 20)
#   BIN       directory holding the console scripts (default: the one of `slgcm-train` on PATH)
#   TRAIN     0: skip the train stage and score RUN_DIR's checkpoint as it is (a job of scripts/search.sh)
#   WINDOW_STEPS  K: export and score the K-step windows of the trajectories (slgcm-export --window-steps) into
#             acts-wK.h5 and report-wK/; the untrained-network null is then exported the same way (--untrained)
set -euo pipefail

if [[ $# -lt 2 || "$1" == -h || "$1" == --help ]]; then
  sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
data=$1 run=$2
shift 2
N_SCORE=${N_SCORE:-1000}
SHUFFLES=${SHUFFLES:-20}
BIN=${BIN:-$(dirname "$(command -v slgcm-train || echo .venv/bin/slgcm-train)")}
TRAIN=${TRAIN:-1}
WINDOW_STEPS=${WINDOW_STEPS:-}
if [[ ! -f "$data/manifest.json" ]]; then
  echo "experiment.sh: error: expected a trajgen dataset (manifest.json) in $data, got none; run trajgen generate first" >&2
  exit 2
fi

say() { printf '\n== %s\n' "$*"; }
# each stage's wall time, printed together at the end (the demo's budget is per stage: docs/results.md, the demo)
times=()
run() {
  printf '$ %s\n' "$*"
  local start=$SECONDS
  "$@"
  times+=("$(basename "$1") $((SECONDS - start)) s")
}
newer() { [[ -e "$1" && ( ! -e "$2" || "$1" -nt "$2" ) ]]; }  # $1 exists and is newer than $2 (or $2 is missing)

ckpt=$run/checkpoints/last.ckpt
# The untrained network (step 0) is the null that gridstats compares every unit against, so always snapshot it.
overrides=(data.root="$data" hydra.run.dir="$run" callbacks.activation_snapshots.n_trajectories="$N_SCORE" "$@")
if [[ ! " ${overrides[*]} " =~ " callbacks.activation_snapshots.every_n_steps=" ]]; then
  overrides+=(callbacks.activation_snapshots.every_n_steps=1000000000)
fi
marker=$run/.trained
if [[ "$TRAIN" == 0 ]]; then
  if [[ ! -f "$ckpt" ]]; then
    echo "experiment.sh: error: expected a checkpoint at $ckpt with TRAIN=0, got none; train it first" >&2
    exit 2
  fi
  say "train: skipped (TRAIN=0; $ckpt)"
elif [[ -f "$marker" && "$(cat "$marker")" == "${overrides[*]}" && -f "$ckpt" ]]; then
  say "train: done already ($ckpt)"
else
  say "train"
  resume=()
  [[ -f "$ckpt" ]] && resume=(ckpt_path="$ckpt")
  run "$BIN/slgcm-train" "${overrides[@]}" "${resume[@]}"
  printf '%s' "${overrides[*]}" > "$marker"
fi

# The target null (random mixtures of the place-cell targets at the same positions) is written beside the export:
# with centre-surround targets such mixtures alone score high on gridness (docs/results.md).
window=() suffix=
[[ -n "$WINDOW_STEPS" ]] && window=(--window-steps "$WINDOW_STEPS") suffix=-w$WINDOW_STEPS
acts=$run/acts$suffix.h5 target_null=$run/target_null$suffix.h5 report=$run/report$suffix
untrained=$run/snapshots/step_00000000.npz
[[ -n "$WINDOW_STEPS" ]] && untrained=$run/untrained$suffix.h5
if newer "$ckpt" "$acts" || [[ ! -f "$target_null" ]] || [[ -n "$WINDOW_STEPS" && ! -f "$untrained" ]]; then
  say "export"
  run "$BIN/slgcm-export" "$ckpt" --data "$data" --split eval --max-trajectories "$N_SCORE" --out "$acts" \
    --target-null "$target_null" "${window[@]}"
  if [[ -n "$WINDOW_STEPS" ]]; then
    # the step-0 snapshot ran whole trajectories: the untrained network's null must see the same windows, whose
    # initial states alone carry the place code
    run "$BIN/slgcm-export" "$ckpt" --untrained --data "$data" --split eval --max-trajectories "$N_SCORE" \
      --out "$untrained" "${window[@]}"
  fi
else say "export: up to date ($acts)"; fi

if newer "$ckpt" "$run/eval/decoding_error.csv"; then
  say "evaluate"
  run "$BIN/slgcm-eval" "$ckpt" --data "$data" --split eval --max-trajectories "$N_SCORE" --out "$run/eval"
else say "evaluate: up to date ($run/eval)"; fi

if newer "$acts" "$report/report.html"; then
  say "score and report"
  extra=()
  for null in "$untrained" "$target_null"; do
    [[ -f "$null" ]] && extra+=(--null "$null")
  done
  for f in "$run/eval/training_curves.png" "$run/eval/decoding_error.png"; do [[ -f "$f" ]] && extra+=(--figure "$f"); done
  run "$BIN/gridstats" report "$acts" --out "$report" --shuffles "$SHUFFLES" "${extra[@]}"
else
  say "score and report: up to date"
  cat "$report/headline.txt" 2>/dev/null || true
  echo "report: $report/report.html"
fi
if [[ ${#times[@]} -gt 0 ]]; then
  printf '\n== wall time per stage: %s\n' "$(IFS=,; echo "${times[*]}" | sed 's/,/, /g')"
  echo "report: $report/report.html"
fi
