# C++ benchmarks; the Python-side scripts in this folder run them side by side.
add_executable(bench_controller_cpp bench_controller_cpp.cpp)
target_link_libraries(bench_controller_cpp PRIVATE formation::core)
