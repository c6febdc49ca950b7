#!/usr/bin/env bash
# The arena comparison of issue 16 (docs/results.md, "Arenas"), resumable: five physics datasets (the 6.4 m square, a
# circle of the same area, the square with four obstacles, a 3.2 m and a 9.6 m square), the hex recipe trained on each
# for the same number of steps with the same place-cell width, every run scored on its 20-step windows (linear layer
# and LSTM), then one table.
#
#   scripts/arenas.sh OUT_DIR [HYDRA_OVERRIDE ...]
#
# Datasets go to OUT_DIR/data/NAME, runs to OUT_DIR/runs/NAME (scripts/experiment.sh with WINDOW_STEPS=20), the table
# to OUT_DIR/table.md. Environment: SHARDS (24) x PER_SHARD (200) trajectories per arena, STEPS (7000) training steps,
# JOBS (2) runs at once, one core each; N_SCORE and SHUFFLES as scripts/experiment.sh. Starts are anywhere the robot
# fits (--start-region free), so that the 9.6 m square is covered by 100-step trajectories too; sigma is 0.30 m in
# every arena (cells.place.sigma_ref_side_m=null), so that a spacing that follows sigma stays, one that follows the
# arena scales.
set -euo pipefail
if [[ $# -lt 1 || "$1" == -h || "$1" == --help ]]; then
  sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
out=$1
shift
here=$(cd "$(dirname "$0")" && pwd)
BIN=${BIN:-$(dirname "$(command -v slgcm-train || echo .venv/bin/slgcm-train)")}
export BIN
SHARDS=${SHARDS:-24} PER_SHARD=${PER_SHARD:-200} STEPS=${STEPS:-7000} JOBS=${JOBS:-2}
mkdir -p "$out/data" "$out/runs"
obstacles=$out/data/obstacles.yaml
cat > "$obstacles" <<'EOF'
# the arena of trajgen/HuskyObstacles-v0: the 6.4 m square with two 0.6 m boxes and two 0.3 m-radius cylinders
obstacles:
  - {kind: box, centre: [1.6, 1.6], size_m: [0.6, 0.6]}
  - {kind: cylinder, centre: [-1.6, 1.6], radius_m: 0.3}
  - {kind: cylinder, centre: [1.6, -1.6], radius_m: 0.3}
  - {kind: box, centre: [-1.6, -1.6], size_m: [0.6, 0.6], yaw_rad: 0.7853981634}
EOF
declare -A arena=(
  [square64]=""
  [circle]="--arena circle --arena-size 7.2219"
  [obstacles]="--arena-file $obstacles"
  [square32]="--arena-size 3.2"
  [square96]="--arena-size 9.6"
)
names=(square64 circle obstacles square32 square96)
for name in "${names[@]}"; do
  # shellcheck disable=SC2086  # the arena options are words
  "$BIN/trajgen" generate --out "$out/data/$name" --backend physics --shards "$SHARDS" --per-shard "$PER_SHARD" \
    --seed 0 --start-region free --workers "$JOBS" -q ${arena[$name]}
done
train_one() {
  local name=$1 out=$2 steps=$3
  shift 3
  OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 WINDOW_STEPS=20 "$here/experiment.sh" "$out/data/$name" "$out/runs/$name" \
    experiment=hex trainer=cpu "trainer.max_steps=$steps" trainer.max_time=null trainer.enable_progress_bar=false \
    callbacks.model_checkpoint.every_n_train_steps=10000 callbacks.activation_snapshots.every_n_steps=1000000000 \
    callbacks.activation_snapshots.n_trajectories=1000 cells.place.sigma_ref_side_m=null seed=0 "$@" \
    > "$out/runs/$name.log" 2>&1 && echo "$name: done" || { echo "$name: failed, see $out/runs/$name.log"; return 1; }
  # the LSTM's hidden units too: where border-like units live (docs/results.md, issue 15)
  "$BIN/gridstats" report "$out/runs/$name/acts-w20.h5" --key lstm --out "$out/runs/$name/report-w20-lstm" \
    --shuffles "${SHUFFLES:-20}" --null "$out/runs/$name/untrained-w20.h5" >> "$out/runs/$name.log" 2>&1
}
export -f train_one
export here
printf '%s\n' "${names[@]}" | xargs -P "$JOBS" -I{} bash -c 'train_one "$@"' _ {} "$out" "$STEPS" "$@"
"$BIN/python" "$here/arena_table.py" "${names[@]/#/$out/runs/}" | tee "$out/table.md"
