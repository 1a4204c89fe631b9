# Cross-compiling formation for 64-bit ARM (Raspberry Pi OS bookworm arm64, Debian arm64)
# with Debian's cross toolchain (crossbuild-essential-arm64) against an arm64 sysroot.
# tools/arm64.sh makes the sysroot and passes it in; by hand:
#   cmake -S . -B build/arm64/cmake -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake \
#         -DFORMATION_ARM64_SYSROOT=/path/to/sysroot -DFORMATION_BUILD_PYTHON=OFF
# The sysroot is a directory tree of Debian arm64 packages (mmdebstrap --variant=extract):
# Debian 12's libyaml-cpp-dev and libopencv-imgcodecs-dev are not multiarch co-installable
# (apt would remove the host's amd64 -dev packages), so the arm64 libraries are not
# installed into the host system.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)

set(FORMATION_ARM64_SYSROOT "$ENV{FORMATION_ARM64_SYSROOT}" CACHE PATH
    "arm64 Debian tree with the -dev packages (tools/arm64.sh makes one)")
if(NOT FORMATION_ARM64_SYSROOT OR NOT IS_DIRECTORY "${FORMATION_ARM64_SYSROOT}/usr/include")
  message(FATAL_ERROR "FORMATION_ARM64_SYSROOT='${FORMATION_ARM64_SYSROOT}' is not an arm64 "
                      "sysroot: run tools/arm64.sh, or pass -DFORMATION_ARM64_SYSROOT=DIR")
endif()
# try_compile() projects read this file again: hand the value on to them.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES FORMATION_ARM64_SYSROOT)
set(CMAKE_SYSROOT "${FORMATION_ARM64_SYSROOT}")

# Libraries, headers and CMake packages from the sysroot only; programs (idlc, the
# Cyclone IDL compiler, which must run here) from the host.
set(CMAKE_FIND_ROOT_PATH "${FORMATION_ARM64_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# The tests run under qemu-user, with the sysroot's loader and libraries: ctest and
# gtest_discover_tests() put this in front of every test binary.
find_program(FORMATION_QEMU_AARCH64 qemu-aarch64)
if(FORMATION_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${FORMATION_QEMU_AARCH64};-L;${FORMATION_ARM64_SYSROOT}")
endif()
