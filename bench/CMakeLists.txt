# C++ benchmarks; the Python-side scripts in this folder run them side by side.
add_executable(bench_controller_cpp bench_controller_cpp.cpp)
target_link_libraries(bench_controller_cpp PRIVATE formation::core)
# A fixed number of default controller steps: the workload tools/arm64_insn_count.py counts.
add_executable(controller_steps controller_steps.cpp)
target_link_libraries(controller_steps PRIVATE formation::core)
# And the mark detector over the sample frames (apps/config/sample_frames), if OpenCV's
# image decoders are there.
find_package(OpenCV 4 QUIET COMPONENTS core imgcodecs)
if(OpenCV_FOUND)
  add_executable(detector_frames detector_frames.cpp)
  target_link_libraries(detector_frames PRIVATE formation::core opencv_imgcodecs)
endif()
