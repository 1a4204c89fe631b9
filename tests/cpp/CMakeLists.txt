find_package(GTest REQUIRED)
include(GoogleTest)

# Every tests/cpp/test_*.cpp is one GoogleTest executable linked to the core.
file(GLOB formation_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${formation_test_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE formation::core opencv_imgproc GTest::gtest GTest::gtest_main)
  # The detector's internal kernels (cpp/src/colour_blobs.hpp) are tested directly.
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
  target_compile_definitions(${name} PRIVATE
    FORMATION_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()
# The scalar reference loops must round as the kernels do (cpp/CMakeLists.txt builds them
# with -ffp-contract=off): gcc contracts a * b + c into one FMA by default in C++, and
# aarch64, unlike the x86-64 baseline, has FMA in every build.
set_source_files_properties(test_detector_kernel.cpp PROPERTIES COMPILE_OPTIONS
  "$<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>")
