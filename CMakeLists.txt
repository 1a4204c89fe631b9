cmake_minimum_required(VERSION 3.18)
project(formation VERSION 0.1.0 LANGUAGES CXX)

# One core target (formation::core) that the Python module, the robot app, the tests
# and the benchmarks all link. Everything else is optional.
option(FORMATION_BUILD_PYTHON "Build the formation_cpp Python module (needs pybind11 >= 2.12)" OFF)
option(FORMATION_BUILD_APPS "Build the on-robot app in apps/" ON)
option(FORMATION_BUILD_TESTS "Build the GoogleTest suite and register it with ctest" ON)
option(FORMATION_BUILD_BENCH "Build the C++ benchmarks in bench/" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# --- fuzzing (fuzz/, tools/fuzz.sh) ---
option(FORMATION_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang; instruments everything with ASan+UBSan)" OFF)
if(FORMATION_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FORMATION_BUILD_FUZZ needs clang (libFuzzer): run tools/fuzz.sh")
  endif()
  # Every library the targets reach is instrumented for coverage and checked by the
  # sanitizers; a finding aborts (no recovery), so libFuzzer stops on it.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
# --- end fuzzing ---

add_subdirectory(cpp)

if(FORMATION_BUILD_PYTHON)
  add_subdirectory(cpp/bindings)
endif()

if(FORMATION_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(FORMATION_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(FORMATION_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# --- fuzzing: corpus replays (ctest label fuzz) and, with FORMATION_BUILD_FUZZ, the fuzzers ---
if(FORMATION_BUILD_TESTS OR FORMATION_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
# --- end fuzzing ---
