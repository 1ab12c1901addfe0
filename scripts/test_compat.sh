#!/usr/bin/env bash
# make test-compat: every compat check of scripts/compat.sh, one after another, each from an empty venv
# (COMPAT_REUSE=1: keep venvs built from the same pins), RLlib with 2 env runners; one summary line per
# check with its wall time; fails if any check fails. Logs: .venv-compat/logs/<check>.log.
#   COMPAT_LIBS="torchrl tianshou" bash scripts/test_compat.sh      # a subset
set -uo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
LIBS=${COMPAT_LIBS:-"rllib torchrl benchmarl agilerl tianshou lerobot pettingzoo-oldest pettingzoo-newest"}
REUSE=(); [[ ${COMPAT_REUSE:-0} == 1 ]] && REUSE=(--reuse)
LOGS=$ROOT/.venv-compat/logs
mkdir -p "$LOGS"
failed=0 summary=() t_all=$(date +%s)
for lib in $LIBS; do
  args=(); [[ $lib == rllib ]] && args=(--num-env-runners 2)
  t0=$(date +%s)
  if bash "$ROOT/scripts/compat.sh" "${REUSE[@]}" "$lib" "${args[@]}" > "$LOGS/$lib.log" 2>&1; then status=OK
  else status=FAILED; failed=1; fi
  line=$(printf "compat %-18s %-6s %5d s   %s" "$lib" "$status" $(( $(date +%s) - t0 )) \
         "$(grep -m1 -o 'torch==.*pz-activetrack==[^ ]*' "$LOGS/$lib.log" || echo "log: $LOGS/$lib.log")")
  echo "$line"; summary+=("$line")
  [[ $status == FAILED ]] && tail -n 15 "$LOGS/$lib.log" | sed 's/^/    /'
done
echo "----"
printf '%s\n' "${summary[@]}"
echo "compat total: $(( $(date +%s) - t_all )) s ($([[ $failed == 0 ]] && echo 'all passed' || echo 'FAILURES'))"
exit $failed
