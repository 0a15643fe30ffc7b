// Times Controller::step for N muscles with the default materials; prints
// ns per muscle-step (median of repetitions). The full runner is bench/run.py.
#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "ephc/controller.h"

int main(int argc, char** argv) {
  const Eigen::Index n = argc > 1 ? std::atol(argv[1]) : 370;
  const int steps = argc > 2 ? std::atoi(argv[2]) : 20000;
  using namespace ephc;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  // Inputs rotate through 64 seeded frames of a sinusoidal motion, so branch
  // predictors cannot learn one fixed pattern.
  const int frames = 64;
  Eigen::ArrayXd l_opt(n), zero = Eigen::ArrayXd::Zero(n);
  Eigen::ArrayXXd lengths(n, frames), velocities(n, frames);
  for (Eigen::Index i = 0; i < n; ++i) {
    l_opt[i] = 0.05 + 0.2 * uni(rng);
    const double phase = 6.283 * uni(rng), omega = 6.283 * (0.5 + 2.0 * uni(rng));
    for (int k = 0; k < frames; ++k) {
      const double t = 0.5 * k / frames;
      lengths(i, k) = l_opt[i] * (1.0 + 0.2 * std::sin(omega * t + phase));
      velocities(i, k) = l_opt[i] * 0.2 * omega * std::cos(omega * t + phase);
    }
  }
  MuscleSet set = MuscleSet::make(l_opt, 1e-4 + zero, std::vector<Mat156>(n, default_mat156(1e6, 5.0)),
                                  std::vector<HatzeParams>(n), 3.0 + zero, 0.1 + zero, 0.025 + zero, 32,
                                  ControlMode::paper, CalciumIntegrator::exact);
  Controller ctrl(set, zero);
  ctrl.set_open_loop(0.05 + zero);
  Eigen::ArrayXd u(n), g(n), a(n), s(n), f(n);
  const StepOutputs out{u.data(), g.data(), a.data(), s.data(), f.data()};
  double t = 0.0;
  std::vector<double> samples;
  for (int rep = 0; rep < 7; ++rep) {
    const auto start = std::chrono::steady_clock::now();
    for (int k = 0; k < steps; ++k) {
      t += 1e-4;
      ctrl.step(t, lengths.col(k % frames), velocities.col(k % frames), out);
    }
    const std::chrono::duration<double> took = std::chrono::steady_clock::now() - start;
    samples.push_back(took.count() / steps / static_cast<double>(n) * 1e9);
  }
  std::sort(samples.begin(), samples.end());
  std::printf("n=%ld ns/muscle-step median %.2f min %.2f (checksum %.6g)\n", static_cast<long>(n), samples[3],
              samples[0], f.sum());
}
