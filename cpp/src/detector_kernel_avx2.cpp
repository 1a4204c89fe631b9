// Compiled with -mavx2 (cpp/CMakeLists.txt); called only when the CPU has it.
#define FORMATION_KERNEL_SUFFIX avx2
#include "detector_kernel.inl"
