// Fuzz target: a leader's shared plan as it comes off the wire (formation::decode_plan,
// the 38-byte form of plan.hpp), then used as the follower's controller uses it. Byte 0
// picks the receiver's lag (0..255 x 10 ms) and whether the step leads others (bit 0 of
// byte 1); the rest is the wire bytes.
//
// Contract: decode_plan accepts only a valid() plan; the plan's velocities stay within
// its own bounds at every period; encoding an accepted plan and decoding it again gives
// the same plan; and FormationController::step with it never returns a non-finite
// command or one beyond the limits (controller.hpp: step never returns NaN).
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "formation/controller.hpp"
#include "formation/plan.hpp"
#include "formation/types.hpp"
#include "fuzz_common.hpp"

namespace {

void check_twist(const formation::Twist2& t, const char* what) {
  if (!std::isfinite(t.v) || !std::isfinite(t.omega))
    fuzz::fail("plan_wire", std::string(what) + ": not finite");
}

formation::FormationController& controller() {
  static formation::FormationController* c = [] {
    formation::ControllerConfig cfg;
    cfg.limits.v_min = 0.0;
    cfg.limits.v_max = 0.6;
    cfg.limits.omega_max = 1.5;
    cfg.limits.a_max = 0.5;
    cfg.limits.alpha_max = 3.0;
    return new formation::FormationController(cfg);
  }();
  return *c;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  const double lag = 0.01 * data[0];  // [s]
  const bool leads = data[1] & 1;
  formation::Plan plan;
  if (!formation::decode_plan(data + 2, size - 2, lag, &plan)) return 0;
  if (!plan.valid()) fuzz::fail("plan_wire", "decode_plan accepted a plan that is not valid()");
  const double tol = 1e-9;
  for (int j : {-3, 0, 1, plan.steps / 2, plan.steps - 1, plan.steps, plan.steps + 7}) {
    const formation::Twist2 t = plan.at(j);
    check_twist(t, "Plan::at");
    if (t.v < plan.v_lo - tol || t.v > plan.v_hi + tol || t.omega < plan.omega_lo - tol ||
        t.omega > plan.omega_hi + tol)
      fuzz::fail("plan_wire", "Plan::at(" + std::to_string(j) + ") outside the plan's own bounds");
  }
  for (double t : {-1.0, 0.0, 0.5 * plan.period, plan.period * plan.steps, 1e6})
    check_twist(plan.at_time(t), "Plan::at_time");
  uint8_t again[formation::kPlanWireBytes];
  formation::encode_plan(plan, again);
  formation::Plan back;
  if (!formation::decode_plan(again, sizeof again, lag, &back))
    fuzz::fail("plan_wire", "an accepted plan, encoded again, does not decode");
  uint8_t twice[formation::kPlanWireBytes];
  formation::encode_plan(back, twice);
  if (std::memcmp(again, twice, sizeof again) != 0)
    fuzz::fail("plan_wire", "encode(decode(encode(plan))) differs from encode(plan)");
  // The follower's step with this plan: the leader 0.8 m ahead, everything else ordinary.
  formation::FormationController& c = controller();
  const formation::StepResult r = c.step(formation::Pose2{0.8, 0.0, 0.0}, plan.twist, formation::Twist2{0.2, 0.0},
                                         formation::Slot{0.8, 3.14159265358979323846}, &plan, leads);
  check_twist(r.twist, "step() command");
  const auto& L = c.config().limits;
  if (r.twist.v < L.v_min - tol || r.twist.v > L.v_max + tol || std::fabs(r.twist.omega) > L.omega_max + tol)
    fuzz::fail("plan_wire", "step() command beyond the limits");
  return 0;
}
