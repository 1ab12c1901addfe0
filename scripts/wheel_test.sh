#!/usr/bin/env bash
# The wheel works outside the checkout: build it from the working tree, install it with
# its train extra into a fresh virtual environment, and from an empty folder run the demo
# and an evaluation of a shipped tracker named by its bare name (found in the wheel's
# package data, see pz_activetrack/tools/home.py). Needs what scripts/setup.sh sets up (a Vulkan
# device); pip's cache and configuration are used as they are.
#
#   bash scripts/wheel_test.sh       # or: make test-wheel (CI: .ci/run)
#
# Environment: PZ_PYTHON (default python3), PZ_TORCH (default 2.13.0),
#              PZ_WHEEL_TEST_DIR (default: a temporary folder, removed afterwards).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTHON="${PZ_PYTHON:-python3}"
TORCH_VERSION="${PZ_TORCH:-2.13.0}"
if [ -n "${PZ_WHEEL_TEST_DIR:-}" ]; then
    WORK="$PZ_WHEEL_TEST_DIR"
    rm -rf "$WORK"
    mkdir -p "$WORK"
else
    WORK="$(mktemp -d -t pz-wheel-test.XXXXXX)"
    trap 'rm -rf "$WORK"' EXIT
fi
LOG="$WORK/step.log"
start=$SECONDS

say() { printf '[wheel-test] %s\n' "$*"; }
die() { printf '[wheel-test] ERROR: %s\n' "$*" >&2; exit 1; }
# a step's output goes to a log that is shown only when the step fails
quiet() { "$@" >"$LOG" 2>&1 || { cat "$LOG" >&2; no_space_hint; die "failed: $*"; }; }
# pip's "[Errno 28]": the fresh venv with torch and the train extra takes about 2 GB
no_space_hint() {
    grep -q "No space left on device" "$LOG" || return 0
    printf '[wheel-test] the disk is full: the test venv needs about 2 GB in %s\n' "$WORK" >&2
    df -h "$WORK" >&2 || true
    printf '[wheel-test] free space there (or set PZ_WHEEL_TEST_DIR to a folder on a larger disk) and rerun\n' >&2
}

# 1. The sources as the working tree has them (tracked and new files, not ignored ones),
#    copied, so that the build neither writes into the checkout nor packs stale build output.
mkdir "$WORK/src"
if git -C "$ROOT" rev-parse --git-dir >/dev/null 2>&1; then
    (cd "$ROOT" && git ls-files -z --cached --others --exclude-standard \
        | while IFS= read -r -d '' f; do [ -f "$f" ] && printf '%s\0' "$f"; done \
        | tar --null -T - -cf -) | tar -xf - -C "$WORK/src"
else
    (cd "$ROOT" && tar --exclude=./.venv --exclude=./runs --exclude=./build --exclude=./dist -cf - .) \
        | tar -xf - -C "$WORK/src"
fi

# 2. A fresh virtual environment outside the checkout; torch first, pinned (an unpinned
#    torch pulled in as a dependency would be a multi-GB CUDA build).
say "virtual environment in $WORK/venv"
quiet "$PYTHON" -m venv "$WORK/venv"
PIP="$WORK/venv/bin/pip"
BIN="$WORK/venv/bin"
say "installing torch==$TORCH_VERSION"
quiet "$PIP" install "torch==$TORCH_VERSION"

# 3. The wheel, and the wheel installed with its train extra.
say "building the wheel"
quiet "$PIP" wheel --no-deps -w "$WORK/dist" "$WORK/src"
WHEEL="$(ls "$WORK"/dist/pz_activetrack-*.whl)"
say "$(basename "$WHEEL"): $(du -h "$WHEEL" | cut -f1)"
quiet "$PIP" install "$WHEEL[train]"

# 4. From an empty folder, with nothing of the checkout on the path.
mkdir "$WORK/empty"
cd "$WORK/empty"
unset PYTHONPATH PZ_ACTIVETRACK_HOME
for script in train eval sweep ship adversary bench demo; do
    [ -x "$BIN/pz-activetrack-$script" ] || die "no console script pz-activetrack-$script"
done
"$BIN/python" - <<'EOF' || die "the installed package does not find its shipped trackers"
from pz_activetrack.tools import home
assert home.checkout() is None and home.home() == home.INSTALLED_HOME, home.home()
assert "setup1_discrete_td" in home.shipped(home.trackers_dir()), home.trackers_dir()
assert "adversary_discrete_negative" in home.shipped(home.targets_dir()), home.targets_dir()
EOF

say "pz-activetrack-eval demo --episodes 1 --max-cycles 20"
quiet "$BIN/pz-activetrack-eval" demo --episodes 1 --max-cycles 20
[ -s demo_output/tables.md ] && ls demo_output/*.mp4 >/dev/null || die "the demo wrote no tables or video"
grep -q '"commit": "pz-activetrack==' demo_output/tables.json || die "tables.json does not name the package version"

say "pz-activetrack-eval run --tracker setup1_discrete_td --episodes 1 --max-cycles 20"
quiet "$BIN/pz-activetrack-eval" run --tracker setup1_discrete_td --episodes 1 --max-cycles 20 --out run_output
[ -s run_output/result.json ] || die "eval run wrote no result.json"

# 5. A user error from a console script: one line naming the script, exit status 2.
status=0
"$BIN/pz-activetrack-eval" run --tracker no_such_tracker 2>"$LOG" || status=$?
[ "$status" = 2 ] && [ "$(wc -l <"$LOG")" = 1 ] && grep -q '^pz-activetrack-eval: error: ' "$LOG" \
    || { cat "$LOG" >&2; die "a user error did not give one line and status 2 (status $status)"; }

say "passed in $((SECONDS - start)) s"
