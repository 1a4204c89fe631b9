find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc)

# The core knows nothing of Python, serial ports or DDS (see STYLE.md).
add_library(formation_core STATIC
  src/predictor.cpp
  src/geometry.cpp
  src/controller.cpp
  src/fast_math.cpp
)
add_library(formation::core ALIAS formation_core)
target_include_directories(formation_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# Link only the OpenCV modules in use (FIELD_NOTES: not ${OpenCV_LIBS}).
target_link_libraries(formation_core PUBLIC Eigen3::Eigen opencv_core opencv_imgproc)
target_compile_options(formation_core PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -O3 -fno-math-errno>)
