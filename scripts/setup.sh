#!/usr/bin/env bash
# One idempotent set-up for pz-activetrack: virtual environment, torch (CPU
# build pinned first), the package in editable mode with its extras, and a
# Vulkan device for SAPIEN's renderer. Fast (about a second) when all of it is
# already in place.
#
#   bash scripts/setup.sh            # or: make setup
#
# Environment: PZ_VENV (default .venv), PZ_PYTHON (default python3),
#              PZ_EXTRAS (default dev), PZ_TORCH (default 2.13.0),
#              PZ_TEST_TOOLS=1 also installs Xvfb (the tests of render_mode="human").
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="${PZ_VENV:-$ROOT/.venv}"
PYTHON="${PZ_PYTHON:-python3}"
EXTRAS="${PZ_EXTRAS:-dev}"
TORCH_VERSION="${PZ_TORCH:-2.13.0}"
STAMP="$VENV/.pz-activetrack-setup"

say() { printf '[setup] %s\n' "$*"; }
LOG="$(mktemp -t pz-setup.XXXXXX)"
trap 'rm -f "$LOG"' EXIT
# pip's output goes to a log that is shown only when a step fails
quiet() { "$@" >"$LOG" 2>&1 || { grep -v "is ignored: it is neither" "$LOG" >&2; no_space_hint; die "failed: $*"; }; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }
# A full disk shows as pip's "[Errno 28]": say where the space is missing and how much the
# set-up takes (the venv with every extra is about 2 GB, torch 0.75 GB of it).
no_space_hint() {
    grep -q "No space left on device" "$LOG" || return 0
    printf '[setup] the disk is full: the virtual environment needs about 2 GB (with every extra) in %s;\n' \
        "$(dirname "$VENV")" >&2
    df -h "$(dirname "$VENV")" "${TMPDIR:-/tmp}" >&2 || true
    printf '[setup] free space there (or set PZ_VENV to a folder on a larger disk) and rerun\n' >&2
}

# 1. Virtual environment (created once, reused afterwards).
if [ ! -x "$VENV/bin/python" ]; then
    say "creating virtual environment $VENV"
    "$PYTHON" -m venv "$VENV" || die "could not create a venv with $PYTHON (install python3-venv)"
fi
PY="$VENV/bin/python"

# 2. Python packages, reinstalled only when pyproject.toml or the torch pin changes.
want="$(sha256sum pyproject.toml | cut -d' ' -f1) torch=$TORCH_VERSION extras=$EXTRAS"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$want" ]; then
    quiet "$PY" -m pip install --upgrade pip
    if [ "$("$PY" -c 'import torch; print(torch.__version__.split("+")[0])' 2>/dev/null)" != "$TORCH_VERSION" ]; then
        # torch first, pinned: an unpinned torch pulls a multi-GB CUDA build.
        say "installing torch==$TORCH_VERSION"
        quiet "$PY" -m pip install "torch==$TORCH_VERSION"
    fi
    say "installing pz-activetrack[$EXTRAS] (editable)"
    quiet "$PY" -m pip install -e ".[$EXTRAS]"
    echo "$want" > "$STAMP"
fi
# opencv-python (a SAPIEN dependency) and opencv-contrib-python-headless (the OpenCV
# baselines' trackers) install the same cv2 folder; whichever came last wins, and only
# the contrib one has CSRT/KCF: reinstall it last when the trackers are missing.
if "$PY" -c "import importlib.util, sys; sys.exit(importlib.util.find_spec('cv2') is None)" 2>/dev/null \
        && ! "$PY" -c "import cv2; cv2.TrackerCSRT" 2>/dev/null; then
    say "making OpenCV's contrib trackers available"
    quiet "$PY" -m pip install --force-reinstall --no-deps "opencv-contrib-python-headless>=5.1,<5.2"
fi

# 3. A Vulkan device for SAPIEN (lavapipe on CPU-only machines, NVIDIA's driver on GPUs).
vulkan_ok() { "$PY" -m pz_activetrack.tools.device_check --quiet "$@"; }
if [ -f "$STAMP.render-ok" ] && vulkan_ok; then
    :  # the device rendered a frame before and still opens: done
elif vulkan_ok --render; then
    touch "$STAMP.render-ok"
else
    codename="$(. /etc/os-release 2>/dev/null && echo "${VERSION_CODENAME:-}")"
    if [ "$codename" = "bookworm" ] && command -v apt-get >/dev/null; then
        # Debian 12's Mesa 22.3 lavapipe lacks VK_KHR_external_semaphore_fd, which
        # SAPIEN 3 needs; bookworm-backports ships Mesa 25 with it.
        [ "$(id -u)" = 0 ] && SUDO="" || SUDO="sudo"
        say "no usable Vulkan device: installing mesa-vulkan-drivers from bookworm-backports"
        if ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
            printf 'Types: deb\nURIs: http://deb.debian.org/debian\nSuites: bookworm-backports\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
                | $SUDO tee /etc/apt/sources.list.d/bookworm-backports.sources >/dev/null
        fi
        quiet $SUDO apt-get update
        quiet env DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -t bookworm-backports \
            mesa-vulkan-drivers libvulkan1
        vulkan_ok --render || { "$PY" -m pz_activetrack.tools.device_check --render; die "still no Vulkan device after installing Mesa from bookworm-backports"; }
        touch "$STAMP.render-ok"
    else
        "$PY" -m pz_activetrack.tools.device_check --render || true
        die "SAPIEN found no Vulkan rendering device. Install a Vulkan driver: on NVIDIA GPUs the NVIDIA driver with its Vulkan ICD (libnvidia-gl); on CPU-only Linux Mesa's lavapipe >= 24.3 (package mesa-vulkan-drivers), plus the Vulkan loader (libvulkan1). Then rerun: bash scripts/setup.sh"
    fi
fi
# 4. Test tools: a virtual X server for the render_mode="human" tests.
if [ "${PZ_TEST_TOOLS:-0}" = 1 ] && ! command -v Xvfb >/dev/null; then
    if command -v apt-get >/dev/null; then
        [ "$(id -u)" = 0 ] && SUDO="" || SUDO="sudo"
        say "installing Xvfb for the tests"
        quiet $SUDO apt-get update
        quiet env DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y xvfb
    else
        die "the tests need Xvfb (X virtual framebuffer) or a display; install it and rerun"
    fi
fi
say "ready: $("$PY" -m pz_activetrack.tools.device_check --describe)"
