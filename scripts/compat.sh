#!/usr/bin/env bash
# Compatibility check of pz-activetrack with one MARL library (or PettingZoo version, or LeRobot's dataset
# library), in its own venv.
#
#   scripts/compat.sh LIB [ARGS...]         LIB: rllib torchrl benchmarl agilerl tianshou
#                                                pettingzoo-oldest pettingzoo-newest lerobot
#   scripts/compat.sh --reuse LIB [ARGS...]  keep .venv-compat/LIB if it was built from the same pins
#                                            (only this package is reinstalled)
#   scripts/compat.sh --lock LIB             resolve compat/LIB.in afresh and rewrite compat/LIB.txt
#
# Steps: a fresh .venv-compat/LIB (git-ignored); torch==2.13.0 first (the CPU build: PIP_FIND_LINKS
# or the index must provide it; installed first so that no library pulls another torch; not for the
# PettingZoo checks, which need no torch); then the
# exact pins of compat/LIB.txt; then this checkout, non-editable, constrained by the same pins; then
# the check: examples/<LIB example> --iterations 2 ARGS (rllib: also python -m train.rllib on a local
# 2-runner Ray cluster), the PettingZoo API tests (scripts/compat_api_check.py), or (lerobot) the
# LeRobot dataset tests (tests/test_record_lerobot.py).
# COMPAT_VENVS=DIR: the venvs in DIR/LIB instead of .venv-compat/LIB (e.g. where .venv-compat cannot be written).
# OMP_WAIT_POLICY=PASSIVE: torch's OpenMP threads otherwise spin between ops and starve the
# simulator in the same process (docs/marl.md, "Pitfalls").
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
REUSE=0 LOCK=0
while [[ ${1:-} == --* ]]; do
  case $1 in --reuse) REUSE=1 ;; --lock) LOCK=1 ;; *) echo "unknown option $1" >&2; exit 2 ;; esac
  shift
done
LIB=${1:?usage: scripts/compat.sh [--reuse|--lock] LIB [ARGS...]}
shift
IN=$ROOT/compat/$LIB.in PINS=$ROOT/compat/$LIB.txt
[[ -f $IN ]] || { echo "no compat/$LIB.in; choose one of: $(cd "$ROOT/compat" && ls *.in | sed 's/\.in$//' | tr '\n' ' ')" >&2; exit 2; }
V=${COMPAT_VENVS:-$ROOT/.venv-compat}/$LIB
PY=$V/bin/python
PIP=("$PY" -m pip --disable-pip-version-check)
TORCH=torch==2.13.0
[[ $LIB == pettingzoo-* ]] && TORCH=""   # the PettingZoo API checks need no torch
export OMP_WAIT_POLICY=PASSIVE

stamp() { sha256sum "$PINS" | cut -c1-16; }

if [[ $LOCK == 1 ]]; then
  rm -rf "$V"; python3.11 -m venv "$V"
  [[ -n $TORCH ]] && "${PIP[@]}" install -q $TORCH
  "${PIP[@]}" install -q -r "$IN"
  "${PIP[@]}" install -q "$ROOT"
  "${PIP[@]}" check
  { echo "# Exact pins for .venv-compat/$LIB (python $("$PY" -c 'import platform; print(platform.python_version())')),"
    echo "# resolved from compat/$LIB.in by scripts/compat.sh --lock $LIB; torch (first, where needed) and pz-activetrack are installed apart."
    "${PIP[@]}" freeze --exclude-editable | grep -v -i -E '^(torch==|pz-activetrack|pip==|setuptools==|wheel==)'
  } > "$PINS"
  stamp > "$V/.pins"
  echo "wrote compat/$LIB.txt ($(grep -c '==' "$PINS") pins)"
  exit 0
fi

[[ -f $PINS ]] || { echo "no compat/$LIB.txt: run scripts/compat.sh --lock $LIB first" >&2; exit 2; }
if [[ $REUSE == 1 && -x $PY && "$(cat "$V/.pins" 2>/dev/null)" == "$(stamp)" ]]; then
  "${PIP[@]}" install -q --no-deps --force-reinstall "$ROOT"
else
  rm -rf "$V"; python3.11 -m venv "$V"
  [[ -n $TORCH ]] && "${PIP[@]}" install -q $TORCH
  "${PIP[@]}" install -q -r "$PINS"
  "${PIP[@]}" install -q -c "$PINS" "$ROOT"
  stamp > "$V/.pins"
fi
if [[ $LIB == lerobot ]]; then
  # lerobot-dataset's opencv-python-headless installs the same cv2 folder as pz-activetrack's opencv-python:
  # reinstalled last, the latter's cv2 (the version the project requires) is the one imported
  "${PIP[@]}" install -q --no-deps --force-reinstall "$(grep -i '^opencv-python==' "$PINS")"
fi
"${PIP[@]}" check
"$PY" - <<'EOF'
import importlib.metadata as m
names = ("torch", "pettingzoo", "gymnasium", "pz-activetrack")
installed = {d.metadata["Name"].lower() for d in m.distributions()}
print(" ".join(f"{p}=={m.version(p) if p in installed else 'absent'}" for p in names))
EOF

# Run the checks from a folder outside the checkout: the installed package is what is tested.
WORK=$(mktemp -d "${TMPDIR:-/tmp}/compat-$LIB.XXXX")
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
case $LIB in
  rllib)
    "$PY" "$ROOT/examples/rllib_ppo.py" --iterations 2 --out "$WORK/example" "$@"
    bash "$ROOT/scripts/compat_ray_cluster.sh" "$V" "$WORK/cluster" ;;
  torchrl) "$PY" "$ROOT/examples/torchrl_ippo.py" --iterations 2 "$@" ;;
  benchmarl) "$PY" "$ROOT/examples/benchmarl_ippo.py" --iterations 2 --out "$WORK/benchmarl" "$@" ;;
  agilerl) "$PY" "$ROOT/examples/agilerl_ippo.py" --iterations 2 --out "$WORK/agilerl" "$@" ;;
  tianshou) "$PY" "$ROOT/examples/tianshou_ppo.py" --iterations 2 --out "$WORK/tianshou" "$@" ;;
  pettingzoo-*) "$PY" "$ROOT/scripts/compat_api_check.py" "$@" ;;
  lerobot) "$PY" -m pytest -q -p no:cacheprovider "$ROOT/tests/test_record_lerobot.py" "$@" ;;
  *) echo "no check for $LIB" >&2; exit 2 ;;
esac
echo "compat $LIB: OK"
