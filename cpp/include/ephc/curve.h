// Piecewise-linear curves with LS-DYNA *DEFINE_CURVE semantics (SPEC 6).
#ifndef EPHC_CURVE_H
#define EPHC_CURVE_H

#include <cstdint>
#include <vector>

namespace ephc {

/// A piecewise-linear function y(x) over strictly increasing abscissae, with
/// linear extrapolation by the end segments' slopes (LS-DYNA behaviour).
/// The stored points are already transformed: x = sfa * a + offa,
/// y = sfo * o + offo (SPEC 6). Immutable after construction.
///
/// The look-up is exact and O(1): a uniform bucket index over the abscissae
/// finds the segment in one or two comparisons (docs/decisions.md D6).
class Curve {
 public:
  /// abscissa, ordinate: the *DEFINE_CURVE points (>= 2, same size, finite,
  /// abscissae strictly increasing after the transform); sfa must be > 0.
  Curve(std::vector<double> abscissa, std::vector<double> ordinate, double sfa = 1.0,
        double sfo = 1.0, double offa = 0.0, double offo = 0.0);

  /// The flat curve y = value everywhere (how constants are stored, D4).
  static Curve constant(double value);

  /// y(q); q outside [x_front, x_back] is extrapolated linearly.
  double value(double q) const {
    const std::size_t i = segment(q);
    return y_[i] + (q - x_[i]) * slope_[i];
  }
  /// dy/dx of the segment containing q (right-hand slope at a breakpoint).
  double slope(double q) const { return slope_[segment(q)]; }

  /// LS-DYNA's LCINT option: the curve resampled at lcint + 1 equally spaced
  /// abscissae between the first and last point (an approximation; lcint >= 1).
  Curve rediscretized(int lcint) const;

  const std::vector<double>& x() const noexcept { return x_; }
  const std::vector<double>& y() const noexcept { return y_; }
  std::size_t size() const noexcept { return x_.size(); }
  double min_ordinate() const noexcept;

  /// Index i of the segment [x_i, x_{i+1}] used for q: 0 below the range (and
  /// for NaN), size() - 2 above it.
  std::size_t segment(double q) const {
    if (!(q > x_.front())) return 0;
    if (q >= x_.back()) return x_.size() - 2;
    std::size_t bucket = static_cast<std::size_t>((q - x_.front()) * bucket_scale_);
    if (bucket >= bucket_.size()) bucket = bucket_.size() - 1;
    std::size_t i = bucket_[bucket];
    // The bucket holds the segment of its left edge; rounding of the bucket
    // computation can put q on either side, so finish with short scans.
    while (x_[i + 1] <= q) ++i;
    while (x_[i] > q) --i;
    return i;
  }

 private:
  void build_index();

  std::vector<double> x_, y_, slope_;
  std::vector<std::uint32_t> bucket_;
  double bucket_scale_ = 0.0;  // buckets per unit abscissa
};

}  // namespace ephc

#endif
