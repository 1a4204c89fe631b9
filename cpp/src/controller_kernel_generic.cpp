#define FORMATION_KERNEL_SUFFIX generic
#include "controller_kernel.inl"

namespace formation {
namespace kernel {

namespace {
using FillFn = void (*)(const PlanArgs&) noexcept;
using ScoreFn = void (*)(const ScoreArgs&) noexcept;
struct Variant {
  FillFn fill;
  ScoreFn score;
  const char* name;
};
Variant resolve() noexcept {
#if defined(FORMATION_HAVE_X86_KERNELS)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
      __builtin_cpu_supports("avx512vl"))
    return {fill_plans_avx512, score_plans_avx512, "avx512"};
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
    return {fill_plans_avx2, score_plans_avx2, "avx2+fma"};
#endif
  return {fill_plans_generic, score_plans_generic, "generic"};
}
const Variant chosen = resolve();
}  // namespace

void fill_plans(const PlanArgs& p) noexcept { chosen.fill(p); }
void score_plans(const ScoreArgs& g) noexcept { chosen.score(g); }
const char* kernel_name() noexcept { return chosen.name; }

}  // namespace kernel
}  // namespace formation
