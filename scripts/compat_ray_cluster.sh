#!/usr/bin/env bash
# python -m train.rllib on a local Ray cluster with 2 env runners, the way a multi-node run joins
# one (docs/selfplay.md, "A Ray cluster"), then scripts/compat_rllib_export.py on what it wrote.
#   scripts/compat_ray_cluster.sh VENV WORKDIR        (called by scripts/compat.sh rllib)
# The cluster is private: its own temp dir and ports (so `ray.init()` elsewhere on this machine never
# joins it), started in its own process group and stopped by killing that group: `ray stop` would
# stop every Ray instance of this machine, other users' runs included.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
V=$1 WORK=$2
PY=$V/bin/python
mkdir -p "$WORK"
TMP=$(mktemp -d /tmp/rc.XXXX)   # short: Ray's socket paths live under it
read -r PORT AGENT METRICS < <("$PY" -c '
import socket
socks = [socket.socket() for _ in range(3)]
for s in socks: s.bind(("127.0.0.1", 0))
print(*(s.getsockname()[1] for s in socks))')
setsid "$V/bin/ray" start --head --block --port "$PORT" --dashboard-agent-listen-port "$AGENT" --metrics-export-port "$METRICS" --num-cpus 3 \
  --include-dashboard=false --disable-usage-stats --temp-dir "$TMP" > "$WORK/ray-head.log" 2>&1 &
HEAD=$!
stop() {
  kill -TERM -- "-$HEAD" 2>/dev/null || true
  for _ in $(seq 20); do kill -0 -- "-$HEAD" 2>/dev/null || break; sleep 0.5; done
  kill -KILL -- "-$HEAD" 2>/dev/null || true
  # anything of this cluster that left the group (found by its private temp dir), by id
  for pid in $(pgrep -f -- "$TMP" || true); do kill -KILL "$pid" 2>/dev/null || true; done
  rm -rf "$TMP"
}
trap stop EXIT
for _ in $(seq 120); do
  grep -q "Ray runtime started" "$WORK/ray-head.log" 2>/dev/null && break
  kill -0 "$HEAD" 2>/dev/null || { cat "$WORK/ray-head.log"; exit 1; }
  sleep 1
done
"$V/bin/ray" status --address "127.0.0.1:$PORT" | grep -E "CPU|node_" || true
"$PY" -m train.rllib --address "127.0.0.1:$PORT" --num-env-runners 2 --iterations 2 --train-batch-size 200 \
  --minibatch-size 100 --num-epochs 1 --max-cycles 100 --checkpoint-every 1 --out "$WORK/run"
"$PY" -m train.rllib --address "127.0.0.1:$PORT" --num-env-runners 1 --out "$WORK/run" --resume --iterations 3
"$PY" "$ROOT/scripts/compat_rllib_export.py" "$WORK/run"
# a tracker started from a trained one (at a learning rate that cannot move it), and a target
# with the scan and the tracker's view of it
"$PY" -m train.rllib --address "127.0.0.1:$PORT" --num-env-runners 1 --iterations 1 --train-batch-size 200 \
  --minibatch-size 100 --num-epochs 1 --max-cycles 100 --init-tracker setup1_discrete_td --tracker-lr 1e-30 \
  --scan-rays 4 --tracker-view --touch-penalty 1.0 --out "$WORK/init"
"$PY" "$ROOT/scripts/compat_rllib_export.py" "$WORK/init" --init setup1_discrete_td
