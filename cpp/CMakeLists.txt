find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc)  # imgproc: the tests

# The core knows nothing of Python, serial ports or DDS (see STYLE.md).
add_library(formation_core STATIC
  src/predictor.cpp
  src/geometry.cpp
  src/controller.cpp src/neighbours.cpp
  src/plan.cpp
  src/controller_kernel_generic.cpp
  src/camera.cpp src/mark.cpp src/detector.cpp src/colour_blobs.cpp
  src/detector/parameters.cpp src/detector/debug.cpp src/detector/ring_decoder.cpp
  src/detector/zones.cpp src/detector/seeds.cpp src/detector/ring_seeds.cpp src/detector/suppress.cpp src/detector/extent.cpp
  src/detector/silhouette.cpp src/detector/columns.cpp src/detector/ring_code.cpp src/detector/far_model.cpp
  src/detector/range.cpp src/detector/luma_limbs.cpp src/detector/azimuth.cpp
  src/text_file.cpp src/file_storage.cpp
  src/detector_kernel_generic.cpp
  src/kernels.cpp
)
add_library(formation::core ALIAS formation_core)
# The controller's candidate loop is built for three instruction sets on x86-64 and chosen
# at run time, so one binary runs everywhere and uses AVX2+FMA or AVX-512 where present.
# gcc's vectoriser flag; clang (tools/fuzz.sh only) has no such option.
set(_formation_vect_cost "$<$<CXX_COMPILER_ID:GNU>:-fvect-cost-model=unlimited>")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  target_sources(formation_core PRIVATE src/controller_kernel_avx2.cpp src/controller_kernel_avx512.cpp
    src/detector_kernel_avx2.cpp src/colour_blobs_avx2.cpp)
  set_source_files_properties(src/controller_kernel_avx2.cpp PROPERTIES COMPILE_OPTIONS
    "-mavx2;-mfma;${_formation_vect_cost}")
  set_source_files_properties(src/controller_kernel_avx512.cpp PROPERTIES COMPILE_OPTIONS
    "-mavx512f;-mavx512dq;-mavx512vl;-mavx2;-mfma;-mprefer-vector-width=512;${_formation_vect_cost}")
  # The ring decoder's codeword fits likewise (AVX2 or the baseline), without FMA: every
  # variant rounds as the scalar code does, so the instruction set never changes a read
  # (detector_kernel.hpp).
  set_source_files_properties(src/detector_kernel_avx2.cpp PROPERTIES COMPILE_OPTIONS
    "-mavx2;-ffp-contract=off")
  # The colour classification straight from BGR pixels (integers only).
  set_source_files_properties(src/colour_blobs_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
endif()
set_source_files_properties(src/detector_kernel_generic.cpp PROPERTIES COMPILE_OPTIONS
  "-ffp-contract=off")
# Loop trip counts are whole blocks of 16 but unknown to the compiler: without this its
# cost model runs the 16-lane refinement grids in the scalar fallback.
set_source_files_properties(src/controller_kernel_generic.cpp PROPERTIES COMPILE_OPTIONS
  "${_formation_vect_cost}")
target_include_directories(formation_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_include_directories(formation_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)  # src/detector/*: "detector/..."
# Link only the OpenCV modules in use (FIELD_NOTES: not ${OpenCV_LIBS}).
target_link_libraries(formation_core PUBLIC Eigen3::Eigen opencv_core)
target_compile_options(formation_core PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -O3 -fno-math-errno -fno-trapping-math>)
