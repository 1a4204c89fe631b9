#include "formation/kernels.hpp"

#include "colour_blobs.hpp"
#include "controller_kernel.hpp"
#include "detector_kernel.hpp"

namespace formation {

KernelVariants kernel_variants() {
  return {kernel::kernel_name(), kernel::code_kernel_name(), detail::classify_kernel_name()};
}

std::string kernel_variants_line() {
  const KernelVariants k = kernel_variants();
  return "controller " + k.controller + ", ring decoder " + k.ring_decoder + ", colour classification " +
         k.colour_classification;
}

}  // namespace formation
