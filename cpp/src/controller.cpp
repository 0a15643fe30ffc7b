#include "ephc/controller.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "ephc/error.h"

namespace ephc {

namespace {
constexpr double kInfinity = std::numeric_limits<double>::infinity();
}  // namespace

Controller::Controller(MuscleSet muscles, const Eigen::Ref<const Eigen::ArrayXd>& calcium_init,
                       bool steady)
    : muscles_((muscles.validate(), std::move(muscles))),
      inv_l_opt_(muscles_.l_opt.inverse()),
      target_("target_length", muscles_.size(), 1.0, is_finite_positive, kFinitePositive),
      open_loop_("open_loop", muscles_.size(), 0.0, is_finite, kFinite),
      feedback_on_(Eigen::ArrayXd::Constant(muscles_.size(), -std::numeric_limits<double>::infinity())),
      calcium_init_(calcium_init),
      steady_(steady),
      calcium_(Eigen::ArrayXd::Zero(muscles_.size())),
      stimulation_(Eigen::ArrayXd::Zero(muscles_.size())),
      delay_(muscles_.delay, muscles_.delay_slots),
      delayed_(Eigen::ArrayXd::Zero(2 * muscles_.size())) {
  check_size("calcium_init", calcium_init_.size(), size());
  if (!steady_)
    check_each("calcium_init", calcium_init_, [](double g) { return g >= 0.0 && g <= 1.0; },
               "in [0, 1]");
  target_.assign_constants(muscles_.l_opt);
}

void Controller::set_feedback_on(const Eigen::Ref<const Eigen::ArrayXd>& times) {
  check_size("feedback_on", times.size(), size());
  check_each("feedback_on", times, [](double x) { return !std::isnan(x); },
             "a time or +/-inf (not NaN)");
  feedback_on_ = times;
}

void Controller::check_inputs(double t, double t_before, const double* length,
                              const double* velocity, Eigen::Index step_index) const {
  // Names are built only when something is wrong.
  const auto name = [step_index](const char* what) {
    return step_index >= 0 ? std::string(what) + " at step " + std::to_string(step_index) : std::string(what);
  };
  if (!std::isfinite(t)) throw_out_of_range(name("t"), -1, t, kFinite);
  if ((initialized() || step_index > 0) && !(t > t_before)) {
    char previous[64];
    std::snprintf(previous, sizeof previous, "%.17g", t_before);
    throw_out_of_range(name("t"), -1, t,
                       std::string("> the previous time ") + previous + " (time must increase strictly)");
  }
  // A vectorised pass answers "all good?"; only a failure pays for the search.
  const Eigen::Map<const Eigen::ArrayXd> l(length, size()), v(velocity, size());
  if (((l > 0.0) && (l < kInfinity) && (v.abs() < kInfinity)).all()) return;
  for (Eigen::Index i = 0; i < size(); ++i) {
    if (!is_finite_positive(length[i])) throw_out_of_range(name("length"), i, length[i], kFinitePositive);
    if (!std::isfinite(velocity[i])) throw_out_of_range(name("velocity"), i, velocity[i], kFinite);
  }
}

void Controller::step(double t, const Eigen::Ref<const Eigen::ArrayXd>& length,
                      const Eigen::Ref<const Eigen::ArrayXd>& velocity, const StepOutputs& out) {
  check_size("length", length.size(), size());
  check_size("velocity", velocity.size(), size());
  check_inputs(t, time(), length.data(), velocity.data(), -1);
  advance(t, length.data(), velocity.data(), out);
}

void Controller::run(const Eigen::Ref<const Eigen::ArrayXd>& times,
                     const Eigen::Ref<const RowArrayXXd>& lengths,
                     const Eigen::Ref<const RowArrayXXd>& velocities, const StepOutputs& out) {
  const Eigen::Index steps = times.size();
  if (lengths.rows() != steps || velocities.rows() != steps || lengths.cols() != size() ||
      velocities.cols() != size())
    throw InputError("length", -1,
                     "lengths and velocities must have shape (n_steps, n_muscles) = (" +
                         std::to_string(steps) + ", " + std::to_string(size()) + "), got (" +
                         std::to_string(lengths.rows()) + ", " + std::to_string(lengths.cols()) +
                         ") and (" + std::to_string(velocities.rows()) + ", " +
                         std::to_string(velocities.cols()) + ")");
  for (Eigen::Index k = 0; k < steps; ++k)
    check_inputs(times[k], k == 0 ? time() : times[k - 1], lengths.row(k).data(),
                 velocities.row(k).data(), k);
  const auto n = static_cast<std::ptrdiff_t>(size());
  for (Eigen::Index k = 0; k < steps; ++k) {
    const std::ptrdiff_t row = k * n;
    advance(times[k], lengths.row(k).data(), velocities.row(k).data(),
            {out.stimulation + row, out.calcium + row, out.activation + row, out.stress + row,
             out.force + row});
  }
}

void Controller::advance(double t, const double* length, const double* velocity,
                         const StepOutputs& out) {
  const Eigen::Index n = size();
  const bool first = !initialized();
  const double dt = t - time();
  // 2. record (t, l, v) and read l(t - delta), v(t - delta) into delayed_ (a
  // separate pass: fusing it into the loop below measured slower).
  if (first) {
    for (Eigen::Index i = 0; i < n; ++i) {
      delayed_[2 * i] = length[i];
      delayed_[2 * i + 1] = velocity[i];
    }
    delay_.initialize(t, delayed_);
  } else {
    const double elapsed = t - delay_.start_time(), elapsed_last = time() - delay_.start_time();
    for (Eigen::Index i = 0; i < n; ++i) {
      const double sample[2] = {length[i], velocity[i]};
      delay_.push_channel(i, elapsed, elapsed_last, sample, delayed_.data() + 2 * i);
    }
  }
  const MuscleSet& ms = muscles_;
  double decay_m = std::numeric_limits<double>::quiet_NaN(), decay = 0.0;  // exp(-m dt) for m = decay_m
  for (Eigen::Index i = 0; i < n; ++i) {
    // 1. calcium over [t_{k-1}, t_k] with u_{k-1} held.
    if (!first) {
      if (ms.hatze_m[i] != decay_m) {
        decay_m = ms.hatze_m[i];
        decay = std::exp(-decay_m * dt);
      }
      calcium_[i] = calcium_step_with_decay(calcium_[i], stimulation_[i], decay_m, dt, decay, ms.integrator);
    }
    // 3-4. schedules and the hybrid stimulation.
    const double u = hybrid_stimulation(
        ms.mode, t >= feedback_on_[i], ms.kp[i], ms.kd[i], inv_l_opt_[i], delayed_[2 * i], delayed_[2 * i + 1],
        target_.value(i, t), ms.mode == ControlMode::ehtm ? target_.slope(i, t) : 0.0, open_loop_.value(i, t));
    if (first) calcium_[i] = steady_ ? u : calcium_init_[i];
    stimulation_[i] = u;
    // 5-6. activation from the current length, then the MAT_156 stress.
    const double stretch = length[i] * inv_l_opt_[i];
    const double a = hatze_activation(calcium_[i], stretch, ms.hatze_rho_c[i], ms.hatze_l_rho[i],
                                      ms.hatze_nu[i], ms.hatze_a_min[i]);
    const auto k = static_cast<std::size_t>(i);
    const double sigma = mat156_stress(ms.pis[i], ms.srm[i], ms.dmp[i], *ms.svs[k], *ms.svr[k], *ms.sfr[k],
                                       ms.ssp[k].get(), ms.ssm[i], ms.cer[i], ms.rate_r17[k] != 0, a, stretch,
                                       velocity[i] * inv_l_opt_[i]);
    out.stimulation[i] = u;
    out.calcium[i] = calcium_[i];
    out.activation[i] = a;
    out.stress[i] = sigma;
    out.force[i] = ms.area[i] * sigma;
  }
  delay_.commit(t);
  ++step_count_;
}

std::size_t Controller::state_bytes_per_muscle() const {
  return 4 * sizeof(double) + DelayLine<2>::bytes_per_channel(muscles_.delay_slots);
}

}  // namespace ephc
