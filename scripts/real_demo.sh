#!/usr/bin/env bash
# docs/real-data.md in one command: real logs imported with `trajgen import`, a network trained elsewhere run on
# them (slgcm-eval, slgcm-export) and its units scored along the real paths (gridstats report).
#
#   scripts/real_demo.sh CKPT TRAIN_DATA [OUT]     # OUT default runs/real
#
# CKPT is a checkpoint of slgcm-train (docs/real-data.md used the hex recipe on a 6.4 m square, dt 0.2 s);
# TRAIN_DATA the dataset it was trained on, whose eval split gives the in-distribution decoding error to compare.
# Environment: BIN (console scripts, default .venv/bin), WINDOW_STEPS (default 20: hex trains on 20-step windows,
# so its units are exported and scored on them), SHUFFLES (default 20), LOGS (default data/real),
# DATA (imported datasets, default data/real-ds).
set -euo pipefail

CKPT=${1:?usage: scripts/real_demo.sh CKPT TRAIN_DATA [OUT]}
TRAIN_DATA=${2:?usage: scripts/real_demo.sh CKPT TRAIN_DATA [OUT]}
OUT=${3:-runs/real}
BIN=${BIN:-.venv/bin}
WINDOW_STEPS=${WINDOW_STEPS:-20}
SHUFFLES=${SHUFFLES:-20}
LOGS=${LOGS:-data/real}
DATA=${DATA:-data/real-ds}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}

run() { printf '+ %s\n' "$*"; "$@"; }
mkdir -p "$OUT"/{train-eval,sargolini,kitti00} "$DATA"

scripts/real_logs.sh "$LOGS"

# 1. import at the network's dt (0.2 s) as consecutive windows of the length it was trained on (WINDOW_STEPS), every
#    step once; all of a log is evaluation data for a network trained elsewhere (--train-fraction 0)
[[ -f $DATA/sargolini/manifest.json ]] || run "$BIN/trajgen" import "$LOGS/sargolini.npz" --kind npz \
  --out "$DATA/sargolini" --dt 0.2 --steps "$WINDOW_STEPS" --train-fraction 0 --name sargolini-2006-rat \
  --licence other -q
[[ -f $DATA/kitti00/manifest.json ]] || run "$BIN/trajgen" import "$LOGS/KITTI_00_gt.txt" --kind kitti \
  --times "$LOGS/KITTI_00_gt_times.txt" --out "$DATA/kitti00" --dt 0.2 --steps "$WINDOW_STEPS" \
  --train-fraction 0 --name kitti-00-gt --licence cc-by-nc-sa-3.0 -q

# 2. decoding error: the training data's own eval split on the same windows, then each log (KITTI lies far outside
#    the arena: without --allow-outside it is refused, which is shown first)
run "$BIN/slgcm-export" "$CKPT" --data "$TRAIN_DATA" --split eval --max-trajectories 1000 \
  --window-steps "$WINDOW_STEPS" --out "$OUT/train-eval/acts.h5" --target-null "$OUT/train-eval/target_null.h5"
run "$BIN/slgcm-export" "$CKPT" --untrained --data "$TRAIN_DATA" --split eval --max-trajectories 1000 \
  --window-steps "$WINDOW_STEPS" --out "$OUT/train-eval/untrained.h5"
run "$BIN/slgcm-eval" "$CKPT" --data "$TRAIN_DATA" --out "$OUT/train-eval" --max-trajectories 1000
run "$BIN/slgcm-eval" "$CKPT" --data "$DATA/sargolini" --out "$OUT/sargolini/eval"
if "$BIN/slgcm-eval" "$CKPT" --data "$DATA/kitti00" --out "$OUT/kitti00/eval" 2>"$OUT/kitti00-refused.txt"; then
  echo "expected KITTI 00 to be refused without --allow-outside" >&2; exit 1
fi
cat "$OUT/kitti00-refused.txt"
run "$BIN/slgcm-eval" "$CKPT" --data "$DATA/kitti00" --out "$OUT/kitti00/eval" --allow-outside

# 3. export with both nulls, and score along the real path
for name in sargolini kitti00; do
  allow=()
  [[ $name == kitti00 ]] && allow=(--allow-outside)
  run "$BIN/slgcm-export" "$CKPT" --data "$DATA/$name" --split eval --out "$OUT/$name/acts.h5" \
    --target-null "$OUT/$name/target_null.h5" "${allow[@]}"
  run "$BIN/slgcm-export" "$CKPT" --untrained --data "$DATA/$name" --split eval --out "$OUT/$name/untrained.h5" \
    "${allow[@]}"
done
# the rat's box is [0, 1]^2 m: its ratemaps over the box itself, 16 bins of 6.25 cm smoothed by one bin
run "$BIN/gridstats" report "$OUT/sargolini/acts.h5" --out "$OUT/sargolini/report" --shuffles "$SHUFFLES" \
  --extent 0,1,0,1 --bins 16 --sigma 1 --null "$OUT/sargolini/untrained.h5" --null "$OUT/sargolini/target_null.h5" \
  --figure "$OUT/sargolini/eval/decoding_error.png"
run "$BIN/gridstats" report "$OUT/kitti00/acts.h5" --out "$OUT/kitti00/report" --shuffles "$SHUFFLES" \
  --null "$OUT/kitti00/untrained.h5" --null "$OUT/kitti00/target_null.h5"
# the training arena's windows, scored the same way, for comparison
run "$BIN/gridstats" report "$OUT/train-eval/acts.h5" --out "$OUT/train-eval/report" --shuffles "$SHUFFLES" \
  --null "$OUT/train-eval/untrained.h5" --null "$OUT/train-eval/target_null.h5"
echo "reports: $OUT/sargolini/report/report.html $OUT/kitti00/report/report.html"
# 4. figures of docs/real-data.md: the paths against the training arena, and the same units over the rat's box along
#    the real path and in the training data (a unit keeps its map if the two correlate)
run "$BIN/python" scripts/real_paths_figure.py "$OUT/sargolini/acts.h5" "$OUT/kitti00/acts.h5" "$OUT/real-paths.png"
run "$BIN/python" scripts/real_transfer.py "$OUT/sargolini/acts.h5" "$OUT/train-eval/acts.h5" \
  --figure "$OUT/real-sargolini-vs-training.png"
run "$BIN/python" scripts/real_transfer.py "$OUT/sargolini/acts.h5" "$OUT/train-eval/acts.h5" --from-step 10
run "$BIN/python" scripts/real_transfer.py "$OUT/sargolini/untrained.h5" "$OUT/train-eval/untrained.h5"
