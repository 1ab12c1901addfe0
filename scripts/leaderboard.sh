#!/usr/bin/env bash
# Score cards of every shipped tracker and baseline at the full benchmark protocol, then the
# leaderboard page (docs/benchmark.md, docs/leaderboard.md).
#
#   scripts/leaderboard.sh [PROCESSES] [TRACKER...]   default: 2 processes, every tracker
#
# Resumable: each card's finished levels are kept in results/benchmark/NAME/levels/, so a run
# stopped anywhere goes on where it stopped. The cheap baselines come first, the OpenCV ones
# last: CSRT costs about 20 ms a step, and its card about 1.6 hours of two cores. After each
# card the page is rebuilt from the complete cards, and lists the trackers still without one.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
PY=${PY:-.venv/bin/python}
P=${1:-2}
shift || true
OUT=results/benchmark
ALL=(privileged passive random)
for model in trackers/*/model.zip trackers/*/policy.pt; do
  [[ -f $model ]] && ALL+=("$(basename "$(dirname "$model")")")
done
ALL+=(kcf csrt)
[[ $# -gt 0 ]] && TRACKERS=("$@") || TRACKERS=("${ALL[@]}")
for tracker in "${TRACKERS[@]}"; do
  echo "== $tracker"
  "$PY" -m eval benchmark --tracker "$tracker" --out "$OUT/$tracker" --processes "$P"
  cards=("$OUT"/*/scorecard.json)
  "$PY" -m eval leaderboard "${cards[@]%/scorecard.json}" --out docs/leaderboard.md \
    --command "scripts/leaderboard.sh" --expected "${ALL[@]}"
done
