#!/usr/bin/env bash
# The README's two quick-start commands, on a fresh Debian 12 with python3, pip, g++, cmake:
#   bash tools/quickstart.sh demo   install everything, then run the main job
#   bash tools/quickstart.sh test   install everything, then run ctest and pytest
# Idempotent: a second run installs nothing new and rebuilds only what changed.
set -euo pipefail

cd "$(dirname "$0")/.."
root=$(pwd)
what=${1:-demo}
case "$what" in
  demo|test|install) ;;
  *) echo "usage: bash tools/quickstart.sh [demo|test|install]" >&2; exit 2 ;;
esac

say() { printf '\n== %s\n' "$*"; }

# 1. System packages (Debian names). Only missing ones are installed.
apt_pkgs=(build-essential pkg-config python3-venv python3-dev
          libeigen3-dev libopencv-dev libgtest-dev libyaml-cpp-dev
          cyclonedds-dev cyclonedds-tools libzstd-dev
          openssl iproute2)  # formation security init; the DDS tests' network namespaces
apt_pkgs+=(libegl1 libgl1-mesa-dri)  # world: mujoco renders offscreen through EGL (Mesa)
# shellcheck source=tools/apt_missing.sh
. "$root/tools/apt_missing.sh"
apt_install_missing "${apt_pkgs[@]}"

# 2. A virtual environment with the build requirements and the package.
venv="$root/.venv"
if [ ! -x "$venv/bin/python" ]; then
  say "venv: creating $venv"
  python3 -m venv "$venv"
fi
py="$venv/bin/python"
say "pip: build requirements and test peers"
"$py" -m pip install -q --upgrade pip
"$py" -m pip install -q "pybind11>=2.12" "scikit-build-core>=0.9" \
  numpy opencv-python-headless matplotlib pyyaml pytest \
  pyserial python-can cantools cyclonedds odrive-can pupil-apriltags \
  mcap foxglove-sdk rosbags "dask[distributed]" pandas mitsuba mujoco
say "pip: building and installing formation (C++ core + formation_cpp)"
"$py" -m pip install -q --no-build-isolation --no-deps "$root"

export MPLBACKEND=Agg
case "$what" in
  install)
    echo "installed: $venv/bin/formation"
    ;;
  demo)
    say "demo: formation simulate diamond (the paper's Fig. 6) -> out/diamond"
    "$venv/bin/formation" simulate diamond --out "$root/out/diamond"
    ;;
  test)
    say "C++: configure, build, ctest"
    cmake -S "$root" -B "$root/build/cpp" -DCMAKE_BUILD_TYPE=Release \
      -DFORMATION_BUILD_PYTHON=OFF -DPython_EXECUTABLE="$py" >/dev/null
    cmake --build "$root/build/cpp" -j "$(nproc)"
    ctest --test-dir "$root/build/cpp" --output-on-failure -j "$(nproc)"
    say "Python: pytest"
    # Exit code 5 (no test collected) is a failure too: pytest returns it as non-zero.
    FORMATION_BUILD_DIR="$root/build/cpp" "$py" -m pytest -q "$root/tests/python"
    ;;
esac
