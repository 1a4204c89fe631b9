#define FORMATION_KERNEL_NAME score_lanes_generic
#define FORMATION_FILL_NAME fill_plans_generic
#include "controller_kernel.inl"

namespace formation {
namespace kernel {

namespace {
bool use_avx2() noexcept {
#if defined(FORMATION_HAVE_AVX2_KERNEL)
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  return false;
#endif
}
using ScoreFn = void (*)(const GridArgs&) noexcept;
using FillFn = void (*)(const PlanArgs&) noexcept;
#if defined(FORMATION_HAVE_AVX2_KERNEL)
const ScoreFn chosen = use_avx2() ? score_lanes_avx2 : score_lanes_generic;
const FillFn chosen_fill = use_avx2() ? fill_plans_avx2 : fill_plans_generic;
#else
const ScoreFn chosen = score_lanes_generic;
const FillFn chosen_fill = fill_plans_generic;
#endif
}  // namespace

void score_lanes(const GridArgs& g) noexcept { chosen(g); }
void fill_plans(const PlanArgs& p) noexcept { chosen_fill(p); }

const char* kernel_name() noexcept {
#if defined(FORMATION_HAVE_AVX2_KERNEL)
  if (chosen == score_lanes_avx2) return "avx2+fma";
#endif
  return "generic";
}

}  // namespace kernel
}  // namespace formation
