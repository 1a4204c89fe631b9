// Compiled with -mavx2 -mfma (cpp/CMakeLists.txt); called only when the CPU has both.
#define FORMATION_KERNEL_SUFFIX avx2
#include "controller_kernel.inl"
