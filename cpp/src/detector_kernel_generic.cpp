#define FORMATION_KERNEL_SUFFIX generic
#include "detector_kernel.inl"

namespace formation {
namespace kernel {

namespace {
using FitFn = void (*)(const CodeFitArgs&) noexcept;
using FarFitFn = void (*)(const FarFitArgs&) noexcept;
struct CodeVariant {
  FitFn fit;
  FarFitFn far;
  const char* name;
};
CodeVariant resolve_code_kernel() noexcept {
#if defined(FORMATION_HAVE_X86_CODE_KERNELS)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2")) return {fit_codes_avx2, fit_codes_far_avx2, "avx2"};
#endif
  return {fit_codes_generic, fit_codes_far_generic, "generic"};
}
const CodeVariant chosen_code_kernel = resolve_code_kernel();
}  // namespace

void fit_codes(const CodeFitArgs& a) noexcept { chosen_code_kernel.fit(a); }
void fit_codes_far(const FarFitArgs& a) noexcept { chosen_code_kernel.far(a); }
const char* code_kernel_name() noexcept { return chosen_code_kernel.name; }

}  // namespace kernel
}  // namespace formation
