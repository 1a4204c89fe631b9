// Microseconds per follower step of the C++ controller, single thread, on varied
// realistic inputs. Usage: bench_controller_cpp [steps_per_config] [--markdown]
// Prints one line per configuration: name, us/step (median of 7 repetitions), evaluations
// (--markdown: the same as a markdown table, for bench/results/).
// The "nb K near/far" configs (refined 21x21 m=10) pass K neighbours to step(): near ones
// 0.4-1.0 m from the follower (inside safe_distance of many plans), far ones 3-5 m away.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <vector>

#include "formation/controller.hpp"
#include "formation/kernels.hpp"

using namespace formation;

namespace {

struct Input {
  Pose2 leader;
  Twist2 leader_twist, own_twist;
  Slot slot;
  Neighbour near[8], far[8];
};

std::vector<Input> make_inputs(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Input> in(n);
  for (auto& s : in) {
    const double d = 0.5 + u(rng), b = -3.1 + 6.2 * u(rng);
    s.leader = Pose2{d * std::cos(b), d * std::sin(b), -0.5 + u(rng)};
    s.leader_twist = Twist2{0.3 * u(rng), -0.3 + 0.6 * u(rng)};
    s.own_twist = Twist2{0.6 * u(rng), -1.0 + 2.0 * u(rng)};
    s.slot = Slot{0.8, (u(rng) < 0.5 ? 150.0 : 220.0) * M_PI / 180.0};
    for (int o = 0; o < 8; ++o) {
      const double bn = 6.2832 * u(rng), bf = 6.2832 * u(rng);
      const double rn = 0.4 + 0.6 * u(rng), rf = 3.0 + 2.0 * u(rng);
      const Twist2 tw{0.3 * u(rng), -0.3 + 0.6 * u(rng)};
      s.near[o] = Neighbour{Pose2{rn * std::cos(bn), rn * std::sin(bn), 6.2832 * u(rng)}, tw};
      s.far[o] = Neighbour{Pose2{rf * std::cos(bf), rf * std::sin(bf), 6.2832 * u(rng)}, tw};
    }
  }
  return in;
}

// n_nb > 0: that many neighbours, near or far ones.
double us_per_step(FormationController& c, const std::vector<Input>& in, int* evals,
                   int n_nb = 0, bool far = false) {
  std::vector<double> reps;
  double sink = 0.0;
  for (int rep = 0; rep < 7; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    for (const auto& s : in) {
      const StepResult r =
          n_nb > 0 ? c.step(s.leader, s.leader_twist, s.own_twist, s.slot, nullptr, 0,
                            far ? s.far : s.near, n_nb)
                   : c.step(s.leader, s.leader_twist, s.own_twist, s.slot);
      sink += r.twist.v;
      *evals = r.evaluations;
    }
    const auto t1 = std::chrono::steady_clock::now();
    reps.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count() / in.size());
  }
  std::sort(reps.begin(), reps.end());
  if (sink == 12345.678) std::puts("");  // keep the loop
  return reps[reps.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int n = 2000;
  bool markdown = false;
  for (int a = 1; a < argc; ++a) {
    if (std::strcmp(argv[a], "--markdown") == 0) {
      markdown = true;
    } else {
      char* end = nullptr;
      const long v = std::strtol(argv[a], &end, 10);
      if (end == argv[a] || *end != '\0') {
        std::fprintf(stderr, "bench_controller_cpp: argument '%s' is neither a step count nor "
                     "--markdown\n", argv[a]);
        return 2;
      }
      n = static_cast<int>(std::max(10L, std::min(v, 1000000L)));
    }
  }
  const auto inputs = make_inputs(n, 7);
  auto row = [markdown](const char* name, double us, int evals) {
    if (markdown)
      std::printf("| %s | %.2f | %d |\n", name, us, evals);
    else
      std::printf("%-20s %10.2f %12d\n", name, us, evals);
  };
  struct Case { const char* name; Method method; int m, samples; };
  const Case cases[] = {
      {"refined 21x21 m=10", Method::Refined, 10, 21}, {"paper   21x21 m=10", Method::Paper, 10, 21},
      {"refined 21x21 m=1 ", Method::Refined, 1, 21},  {"refined 21x21 m=3 ", Method::Refined, 3, 21},
      {"refined 21x21 m=20", Method::Refined, 20, 21}, {"paper   11x11 m=10", Method::Paper, 10, 11},
  };
  if (markdown) {
    std::printf("kernels: %s; %d inputs per config, median of 7 repetitions\n\n",
                formation::kernel_variants_line().c_str(), n);
    std::printf("| config | us/step | evaluations |\n|---|---|---|\n");
  } else {
    std::printf("kernels: %s\n", formation::kernel_variants_line().c_str());
    std::printf("%-20s %10s %12s\n", "config", "us/step", "evaluations");
  }
  for (const Case& k : cases) {
    ControllerConfig cfg;
    cfg.method = k.method;
    cfg.horizon = k.m;
    cfg.samples_v = cfg.samples_omega = k.samples;
    FormationController c(cfg);
    int evals = 0;
    const double us = us_per_step(c, inputs, &evals);
    row(k.name, us, evals);
  }
  for (const bool far : {false, true}) {
    for (const int n_nb : {1, 3, 8}) {
      FormationController c{ControllerConfig{}};
      int evals = 0;
      const double us = us_per_step(c, inputs, &evals, n_nb, far);
      char name[32];
      std::snprintf(name, sizeof name, "nb %d %s", n_nb, far ? "far" : "near");
      row(name, us, evals);
    }
  }
  return 0;
}
