// Branch-free max and min for the kernel's clamps. GCC compiles
// `x > 0.0 ? x : 0.0` to a conditional jump, which mispredicts on data such
// as muscles where about half the PD terms clamp at zero; the SSE2 max/min
// instructions have exactly the ternary's semantics.
#ifndef EPHC_BRANCHLESS_H
#define EPHC_BRANCHLESS_H

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#endif

namespace ephc {

/// x > low ? x : low (NaN gives low).
inline double max_of(double x, double low) {
#if defined(__SSE2__) || defined(_M_X64)
  return _mm_cvtsd_f64(_mm_max_sd(_mm_set_sd(x), _mm_set_sd(low)));
#else
  return x > low ? x : low;
#endif
}

/// x < high ? x : high (NaN gives high).
inline double min_of(double x, double high) {
#if defined(__SSE2__) || defined(_M_X64)
  return _mm_cvtsd_f64(_mm_min_sd(_mm_set_sd(x), _mm_set_sd(high)));
#else
  return x < high ? x : high;
#endif
}

/// x clamped into [low, high] (NaN gives high: callers pass finite values).
inline double clamp_to(double x, double low, double high) { return min_of(max_of(x, low), high); }

}  // namespace ephc

#endif
