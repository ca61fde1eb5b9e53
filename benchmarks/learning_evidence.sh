#!/usr/bin/env bash
# The learning evidence of the core issue: VD-DDPG and DDPG, seed 0, the paper's schedule, two runs at a time.
# Usage: bash benchmarks/learning_evidence.sh [OUT_DIR]   (default runs/evidence); then
#        .venv/bin/python benchmarks/summarize_runs.py OUT_DIR
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/evidence}
mkdir -p "$OUT"
jobs=(
  "vd-ddpg HalfCheetah-v5 none 0 100000"
  "vd-ddpg HalfCheetah-v5 sparse 32 100000"
  "vd-ddpg InvertedDoublePendulum-v5 none 0 50000"
  "ddpg InvertedDoublePendulum-v5 none 0 50000"
  "ddpg HalfCheetah-v5 none 0 100000"
  "ddpg HalfCheetah-v5 sparse 32 100000"
)
run() {
  set -- $1
  local name="$1-$2-$3$4"
  [ -f "$OUT/$name/metrics.jsonl" ] && grep -q '"completed"' "$OUT/$name/metrics.jsonl" && return 0
  rm -rf "${OUT:?}/$name"
  OMP_NUM_THREADS=1 .venv/bin/python -m vdfp train --algo "$1" --env "$2" --delay-mode "$3" --delay "$4" \
    --steps "$5" --seed 0 --checkpoint-every 25000 --out "$OUT/$name" --no-progress > "$OUT/$name.log" 2>&1
}
export -f run
export OUT
printf '%s\n' "${jobs[@]}" | xargs -P 2 -I{} bash -c 'run "{}"'
