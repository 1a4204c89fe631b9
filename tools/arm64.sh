#!/usr/bin/env bash
# Cross-builds formation-robot, the core and the C++ tests for arm64 (Raspberry Pi OS
# bookworm arm64, Debian 12 arm64) and runs the tests under qemu-user:
#   bash tools/arm64.sh          sysroot (cached), configure, build, ctest under qemu
#   bash tools/arm64.sh count    the same, then tools/arm64_insn_count.py, which writes
#                                bench/results/arm64.md (needs a native build, see below)
# Environment: JOBS (build jobs, default 1), FORMATION_ARM64_DIR (default build/arm64),
# FORMATION_X86_BUILD (the native build `count` compares against, default build/arm64/x86).
#
# The arm64 libraries come as a Debian arm64 tree in build/arm64/sysroot (mmdebstrap
# --variant=extract; made once, then reused while the package list below is unchanged),
# not as multiarch packages in the host: Debian 12's libyaml-cpp-dev and
# libopencv-imgcodecs-dev cannot be installed for amd64 and arm64 side by side.
# Each part prints the seconds it took; docs/deployment.md ("ARM64") quotes them.
set -euo pipefail

cd "$(dirname "$0")/.."
root=$(pwd)
what=${1:-test}
case "$what" in
  test|count) ;;
  *) echo "usage: bash tools/arm64.sh [test|count]" >&2; exit 2 ;;
esac
jobs=${JOBS:-1}
dir=${FORMATION_ARM64_DIR:-$root/build/arm64}
sysroot=$dir/sysroot
build=$dir/cmake
suite=bookworm
mirror=${FORMATION_ARM64_MIRROR:-http://deb.debian.org/debian}
# What the core, formation-robot and its tests link (apps/CMakeLists.txt): the -dev
# packages of Debian's own arm64 builds, with their dependencies. libopencv-dev, not
# only the modules used: OpenCVConfig.cmake is in it, and it checks every module's files.
sysroot_pkgs=(libc6-dev libstdc++-12-dev libeigen3-dev libopencv-dev libyaml-cpp-dev
              cyclonedds-dev libgtest-dev libzstd-dev)
# On the host: the cross compiler, qemu-user, mmdebstrap, and idlc (it runs here).
host_pkgs=(crossbuild-essential-arm64 binutils-aarch64-linux-gnu qemu-user mmdebstrap
           cyclonedds-tools file)

say() { printf '\n== %s\n' "$*"; }
declare -a timings=()
part_start=0
part() { part_start=$SECONDS; say "$1"; current_part=$1; }
part_done() { timings+=("$(printf '%-26s %5d s' "$current_part" $((SECONDS - part_start)))"); }

# 1. Host tools (Debian names). Only missing ones are installed.
part "host tools"
command -v cmake >/dev/null || host_pkgs+=(cmake)  # any cmake >= 3.18 will do
# shellcheck source=tools/apt_missing.sh
. "$root/tools/apt_missing.sh"
apt_install_missing "${host_pkgs[@]}"
part_done

# 2. The arm64 sysroot, made once per package list.
part "sysroot"; echo "$sysroot"
stamp="$suite ${sysroot_pkgs[*]}"
if [ -f "$sysroot/.formation-sysroot" ] && [ "$(cat "$sysroot/.formation-sysroot")" = "$stamp" ]; then
  echo "cached: $stamp"
else
  rm -rf "$sysroot" "$sysroot.partial"
  mkdir -p "$dir"
  include=$(IFS=,; echo "${sysroot_pkgs[*]}")
  mmdebstrap --quiet --variant=extract --architectures=arm64 --include="$include" \
    "$suite" "$sysroot.partial" "$mirror"
  # Absolute symlinks (libm.so -> /lib/aarch64-linux-gnu/libm.so.6) would resolve in the
  # host's tree: the linker would find nothing, or the host's amd64 files. Make each one
  # relative, inside the sysroot.
  find "$sysroot.partial" -type l -lname '/*' -print0 |
    while IFS= read -r -d '' link; do
      target=$(readlink "$link")
      ln -sfn "$(realpath -m --relative-to="$(dirname "$link")" "$sysroot.partial$target")" "$link"
    done
  # Nothing was configured, so update-alternatives never ran: libblas.so.3 and
  # liblapack.so.3 (OpenCV's core needs both) are not linked yet to the reference
  # implementations in blas/ and lapack/.
  multiarch=$sysroot.partial/usr/lib/aarch64-linux-gnu
  for lib in blas/libblas.so.3 lapack/liblapack.so.3; do
    [ -e "$multiarch/$(basename "$lib")" ] || ln -s "$lib" "$multiarch/$(basename "$lib")"
  done
  # qemu-aarch64 -L looks up absolute paths in the sysroot first: its dev/ (the empty
  # device nodes mmdebstrap leaves) would hide the host's /dev/ptmx and /dev/null from the tests.
  rm -rf "$sysroot.partial/dev" "$sysroot.partial/proc" "$sysroot.partial/sys"
  echo "$stamp" > "$sysroot.partial/.formation-sysroot"
  mv "$sysroot.partial" "$sysroot"
fi
du -sh "$sysroot" | cut -f1 | sed 's/^/size: /'
part_done

# 3. Configure: the toolchain file points every find_package() at the sysroot and makes
# qemu-aarch64 -L sysroot the emulator of every test binary.
part "configure"; echo "$build"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_TOOLCHAIN_FILE="$root/cmake/toolchain-aarch64.cmake" \
  -DFORMATION_ARM64_SYSROOT="$sysroot" -DFORMATION_BUILD_PYTHON=OFF >/dev/null
part_done

# 4. Build the core, formation-robot, the C++ tests and the benchmarks.
part "build (-j$jobs)"
cmake --build "$build" -j "$jobs"
file "$build/apps/formation-robot" | sed 's/, BuildID.*//'
part_done

# 5. The C++ tests under qemu-user (ctest prefixes each with the emulator).
part "ctest under qemu-aarch64"
qemu-aarch64 -L "$sysroot" "$build/bench/controller_steps" 1
tests_rc=0
ctest --test-dir "$build" --output-on-failure -j "$jobs" --timeout 600 2>&1 |
  tee "$dir/ctest.log" || tests_rc=$?
ctest_summary=$(grep -m1 'tests passed' "$dir/ctest.log" || true)
part_done

# 6. Optionally: instructions per controller step, aarch64 against x86-64.
if [ "$what" = count ]; then
  part "instruction counts"
  x86=${FORMATION_X86_BUILD:-$dir/x86}
  if [ ! -f "$x86/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$x86" -DCMAKE_BUILD_TYPE=Release -DFORMATION_BUILD_PYTHON=OFF \
      -DFORMATION_BUILD_APPS=OFF -DFORMATION_BUILD_TESTS=OFF >/dev/null
  fi
  cmake --build "$x86" -j "$jobs" --target controller_steps detector_frames
  python3 "$root/tools/arm64_insn_count.py" --arm64-build "$build" --sysroot "$sysroot" \
    --x86-build "$x86"
  part_done
fi

say "arm64: done ($(uname -m) host, $(nproc) cores); ctest exit $tests_rc"
printf '%s\n' "${timings[@]}"
if [ "$what" = count ]; then
  # The run's own times, under the results the script just wrote.
  {
    echo
    echo "## This run of \`JOBS=$jobs bash tools/arm64.sh count\`"
    echo
    echo "$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), $(nproc) cores, Linux $(uname -r); ctest: ${ctest_summary:-?}"
    echo
    echo '```'
    printf '%s\n' "${timings[@]}"
    echo '```'
  } >> "$root/bench/results/arm64.md"
fi
exit "$tests_rc"
