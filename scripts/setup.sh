#!/usr/bin/env bash
# Installs what coilpick needs to build and test on Debian/Ubuntu, and nothing that is there
# already. Safe to run again and again. Uses sudo when not root.
set -euo pipefail

# System OpenCV for the opencv crate (its bindings are generated with libclang), Mesa so
# that GUI tests render on the CPU and the GUI runs under Xvfb, and Python 3 with venv for the
# example clients the vision server is tested with (the line-protocol client uses the standard
# library; the Modbus client pymodbus, installed into .venv from docs/robots/requirements.txt).
# Aravis 0.8 for the GenICam cameras (its .pc file needs libusb's, which the package does not
# pull in; its GStreamer element `aravissrc` needs the base plugins for OpenCV's appsink), and
# iproute2 and util-linux (`ip`, `unshare`) for the camera tests' private network namespace.
packages=(
  pkg-config libopencv-dev clang libclang-dev
  libegl-mesa0 libgl1-mesa-dri mesa-vulkan-drivers libegl1 libxkbcommon-x11-0 xvfb
  python3 python3-venv
  libaravis-dev libusb-1.0-0-dev gstreamer1.0-plugins-base iproute2 util-linux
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

# The Python clients' packages, in .venv beside the repository's files; rebuilt only when
# docs/robots/requirements.txt changes.
python_venv() {
  local root req venv
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  req="$root/docs/robots/requirements.txt"
  venv="$root/.venv"
  if [ -x "$venv/bin/python3" ] && cmp -s "$req" "$venv/requirements.installed"; then
    echo "coilpick setup: .venv up to date."
    return 0
  fi
  echo "coilpick setup: creating .venv from docs/robots/requirements.txt"
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/python3" -m pip install --quiet --disable-pip-version-check -r "$req"
  cp "$req" "$venv/requirements.installed"
}

if [ ${#missing[@]} -eq 0 ]; then
  echo "coilpick setup: all system packages present."
  python_venv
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
python_venv
echo "coilpick setup: done."
