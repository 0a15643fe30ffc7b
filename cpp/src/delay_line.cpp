#include "ephc/delay_line.h"

#include "ephc/error.h"

namespace ephc {

DelayLine::DelayLine(const Eigen::Ref<const Eigen::ArrayXd>& delay, int slots) : delay_(delay) {
  check_each("delay", delay_, is_finite_nonnegative, kFiniteNonnegative);
  if (slots < 1) throw_out_of_range("delay_slots", -1, slots, "an integer >= 1");
  grid_rate_ = (delay_ > 0.0).select(static_cast<double>(slots) / delay_, 0.0);
  values_.setZero(slots + 1, delay_.size());
  last_value_.setZero(delay_.size());
}

void DelayLine::initialize(double t0, const Eigen::Ref<const Eigen::ArrayXd>& x0) {
  check_size("x0", x0.size(), channels());
  values_.rowwise() = x0.transpose();
  last_value_ = x0;
  t0_ = t_last_ = t0;
  initialized_ = true;
}

void DelayLine::record(double t, const Eigen::Ref<const Eigen::ArrayXd>& x) {
  check_size("x", x.size(), channels());
  if (!initialized_) throw InputError("t", -1, "record() before initialize()");
  if (!(t > t_last_)) throw_out_of_range("t", -1, t, "> the last sample's time " + std::to_string(t_last_));
  for (Eigen::Index i = 0; i < channels(); ++i) record_channel(i, t, x[i]);
  commit(t);
}

void DelayLine::read(Eigen::Ref<Eigen::ArrayXd> out) const {
  check_size("out", out.size(), channels());
  for (Eigen::Index i = 0; i < channels(); ++i) out[i] = read_channel(i);
}

}  // namespace ephc
