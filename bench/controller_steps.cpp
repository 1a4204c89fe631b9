// Runs the default controller (refined, 21 x 21, m = 10) for a given number of steps on
// varied realistic inputs, and nothing else: a fixed workload for counting instructions
// under an emulator (tools/arm64_insn_count.py), where timings mean nothing.
// Usage: controller_steps STEPS   (0: set-up only, the baseline to subtract)
// Prints the kernel variant that ran and a checksum of the commands.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "formation/controller.hpp"
#include "formation/kernels.hpp"

using namespace formation;

int main(int argc, char** argv) {
  const int steps = argc > 1 ? std::atoi(argv[1]) : 100;
  FormationController ctrl{ControllerConfig{}};
  // The same input distribution as bench_controller_cpp: leader 0.5-1.5 m away in any
  // direction, the paper's two slots.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double sum = 0.0;
  for (int k = 0; k < steps; ++k) {
    const double d = 0.5 + u(rng), b = -3.1 + 6.2 * u(rng);
    const Pose2 leader{d * std::cos(b), d * std::sin(b), -0.5 + u(rng)};
    const Twist2 leader_twist{0.3 * u(rng), -0.3 + 0.6 * u(rng)};
    const Twist2 own_twist{0.6 * u(rng), -1.0 + 2.0 * u(rng)};
    const Slot slot{0.8, (u(rng) < 0.5 ? 150.0 : 220.0) * M_PI / 180.0};
    const StepResult r = ctrl.step(leader, leader_twist, own_twist, slot);
    sum += r.twist.v + r.twist.omega;
  }
  std::printf("kernel %s steps %d checksum %.9g\n", kernel_variants().controller.c_str(), steps, sum);
  return 0;
}
