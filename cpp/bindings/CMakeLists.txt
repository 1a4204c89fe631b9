# pybind11 from PyPI (>= 2.12): Debian's 2.10 segfaults with numpy 2 (FIELD_NOTES).
find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.12 CONFIG REQUIRED)

pybind11_add_module(formation_cpp
  module.cpp
  core.cpp
  vision.cpp
  neighbours.cpp
)
target_link_libraries(formation_cpp PRIVATE formation::core)
target_compile_options(formation_cpp PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-O2>)
install(TARGETS formation_cpp LIBRARY DESTINATION .)
