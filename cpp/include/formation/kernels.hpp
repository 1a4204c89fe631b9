#pragma once
//! @file kernels.hpp
//! Which instruction-set variant of each hot loop this process runs. One binary carries
//! several and picks, once at load time, the best the CPU has; all variants of a loop give
//! the same results (tested), so this changes only the speed. Benchmarks print it, and
//! formation-robot logs it at start, so that times from two machines can be compared.

#include <string>

namespace formation {

struct KernelVariants {
  std::string controller;             //!< candidate loop: "avx512", "avx2+fma" or "generic"
  std::string ring_decoder;           //!< codeword fits: "avx2" or "generic"
  std::string colour_classification;  //!< "avx2" (from BGR rows) or "split" (on planes)
};

//! The variants chosen on this CPU.
KernelVariants kernel_variants();

//! One line: "controller avx2+fma, ring decoder avx2, colour classification avx2".
std::string kernel_variants_line();

}  // namespace formation
