#!/usr/bin/env bash
# Installs what coilpick needs to build and test on Debian/Ubuntu, and nothing that is there
# already. Safe to run again and again. Uses sudo when not root.
set -euo pipefail

# System OpenCV for the opencv crate (its bindings are generated with libclang), Mesa so
# that GUI tests render on the CPU and the GUI runs under Xvfb, and Python 3 for the example
# client the vision server is tested with (standard library only).
packages=(
  pkg-config libopencv-dev clang libclang-dev
  libegl-mesa0 libgl1-mesa-dri mesa-vulkan-drivers libegl1 libxkbcommon-x11-0 xvfb
  python3
)

if ! command -v cargo >/dev/null 2>&1; then
  echo "coilpick setup: cargo is not installed. Install Rust 1.95 or newer (https://rustup.rs), then run this again." >&2
  exit 1
fi

if ! command -v dpkg-query >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1; then
  echo "coilpick setup: this is not a Debian/Ubuntu system. Install by hand: OpenCV 4 development files" >&2
  echo "  (with pkg-config), clang with libclang, and Mesa (EGL/GL/Vulkan) plus Xvfb for the GUI tests." >&2
  if pkg-config --exists opencv4 2>/dev/null; then
    echo "coilpick setup: OpenCV $(pkg-config --modversion opencv4) found; continuing." >&2
    exit 0
  fi
  exit 1
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "coilpick setup: all system packages present."
  exit 0
fi

sudo=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then
    sudo="sudo"
  else
    echo "coilpick setup: need root to install: ${missing[*]} (no sudo found)." >&2
    exit 1
  fi
fi

echo "coilpick setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "coilpick setup: done."
