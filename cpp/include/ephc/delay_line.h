// Neural delay line with bounded memory (SPEC 3; docs/decisions.md D1).
#ifndef EPHC_DELAY_LINE_H
#define EPHC_DELAY_LINE_H

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace ephc {

/// Delays n channels (one per muscle) by a per-channel delay. Each channel
/// keeps K + 1 values on a uniform grid of spacing delay / K anchored at the
/// first sample's time t0, so memory does not depend on the caller's step.
/// Grid indices are integers (grid times are t0 + j delay / K, never
/// accumulated), so long runs do not drift.
class DelayLine {
 public:
  /// delay: per channel, finite and >= 0 [time] (0: no delay), shape (n,);
  /// slots: K >= 1 grid intervals per delay.
  DelayLine(const Eigen::Ref<const Eigen::ArrayXd>& delay, int slots);

  /// First sample (t0, x0): every grid value becomes x0. x0 shape (n,).
  void initialize(double t0, const Eigen::Ref<const Eigen::ArrayXd>& x0);
  /// Sample (t, x) with t > the last sample's time: every grid time in
  /// (t_last, t] gets the value interpolated linearly between the two samples.
  void record(double t, const Eigen::Ref<const Eigen::ArrayXd>& x);
  /// x(t_last - delay) per channel, interpolated between the two bracketing
  /// grid values; x(t0) while t_last - delay <= t0. out shape (n,).
  void read(Eigen::Ref<Eigen::ArrayXd> out) const;

  /// Per-channel forms used by the fused controller kernel.
  void record_channel(Eigen::Index i, double t, double x) {
    if (grid_rate_[i] == 0.0) {
      last_value_[i] = x;
      return;
    }
    const double p_last = (t_last_ - t0_) * grid_rate_[i];
    const double p_now = (t - t0_) * grid_rate_[i];
    const std::int64_t slots = ring_size() - 1;
    std::int64_t first = static_cast<std::int64_t>(std::floor(p_last)) + 1;
    const std::int64_t last = static_cast<std::int64_t>(std::floor(p_now));
    if (last - first > slots) first = last - slots;  // older points would be overwritten
    const double x_last = last_value_[i];
    for (std::int64_t j = first; j <= last; ++j) {
      const double w = (static_cast<double>(j) - p_last) / (p_now - p_last);
      values_(slot(j), i) = x_last + w * (x - x_last);
    }
    last_value_[i] = x;
  }
  double read_channel(Eigen::Index i) const {
    if (grid_rate_[i] == 0.0) return last_value_[i];
    const double p = (t_last_ - t0_) * grid_rate_[i];
    const double k = static_cast<double>(ring_size() - 1);
    if (p - k <= 0.0) return values_(0, i);
    const double whole = std::floor(p);
    const double frac = p - whole;
    const std::int64_t j = static_cast<std::int64_t>(whole) - (ring_size() - 1);
    const double lo = values_(slot(j), i), hi = values_(slot(j + 1), i);
    return lo + frac * (hi - lo);
  }
  /// Advances the common clock after all channels were recorded at t.
  void commit(double t) { t_last_ = t; }

  bool initialized() const noexcept { return initialized_; }
  Eigen::Index channels() const noexcept { return delay_.size(); }
  int slots() const noexcept { return static_cast<int>(values_.rows()) - 1; }
  double start_time() const noexcept { return t0_; }
  double last_time() const noexcept { return t_last_; }
  const Eigen::ArrayXd& delay() const noexcept { return delay_; }
  /// Bytes of state per channel: K + 1 grid values and the last sample.
  static std::size_t bytes_per_channel(int slots) { return sizeof(double) * (slots + 2); }

 private:
  std::int64_t ring_size() const noexcept { return values_.rows(); }
  Eigen::Index slot(std::int64_t j) const noexcept { return static_cast<Eigen::Index>(j % ring_size()); }

  Eigen::ArrayXd delay_;       // per channel [time]
  Eigen::ArrayXd grid_rate_;   // K / delay [1/time], 0 for no delay
  Eigen::ArrayXXd values_;     // (K + 1, n): column i is channel i's ring
  Eigen::ArrayXd last_value_;  // the last sample per channel
  double t0_ = 0.0, t_last_ = 0.0;
  bool initialized_ = false;
};

}  // namespace ephc

#endif
