// Compiled with AVX-512 F/DQ/VL and 512-bit vectors preferred (cpp/CMakeLists.txt);
// called only when the CPU has them.
#define FORMATION_KERNEL_SUFFIX avx512
#include "controller_kernel.inl"
