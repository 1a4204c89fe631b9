// Compiled with -mavx2 -mfma (see cpp/CMakeLists.txt); only called when the CPU has both.
#define FORMATION_KERNEL_NAME score_lanes_avx2
#define FORMATION_FILL_NAME fill_plans_avx2
#include "controller_kernel.inl"
