// atan2 for the dihedral angle of every edge at every step, branch-light and inlined: the libm
// call was the largest single cost of the bending forces (a third of the membrane time at
// n = 8). Same result as std::atan2 to rounding (a few 1e-16, tests/test_membrane.py).
//
// Octant reduction to t = min(|x|, |y|) / max(|x|, |y|) in [0, 1], then t > tan(pi/8) to
// (t - 1)/(t + 1) with pi/4 added back, so the polynomial sees |t| <= tan(pi/8):
// atan(t) = t + t z P(z), z = t^2, P of degree 10 fitted by tools/fit_atan2.py (least squares on
// Chebyshev nodes against 40-digit atan; largest relative error of this evaluation 2.0e-16).
#pragma once
#include <cmath>

#include "membrane/inline.hpp"

namespace rbcflow::membrane {

RBCFLOW_MEMBRANE_INLINE double atan2_poly(double y, double x) {
  constexpr double kPi = 3.14159265358979323846;
  constexpr double kTanPi8 = 0.41421356237309504880;  // sqrt(2) - 1
  const double ax = std::fabs(x), ay = std::fabs(y);
  const bool swap = ay > ax;
  const double num = swap ? ax : ay, den = swap ? ay : ax;
  // 0/0 (a degenerate triangle pair) gives 0 as std::atan2 does; NaN stays NaN.
  const double t = den == 0.0 ? 0.0 : num / den;
  const bool reduce = t > kTanPi8;
  const double r = reduce ? (t - 1.0) / (t + 1.0) : t;
  const double z = r * r;
  double p = -0.01920204079094215;
  p = p * z + 0.039253220456908086;
  p = p * z - 0.05086235608971164;
  p = p * z + 0.0585830757755603;
  p = p * z - 0.06664530820343802;
  p = p * z + 0.07692184656297359;
  p = p * z - 0.09090904645697631;
  p = p * z + 0.1111111101704881;
  p = p * z - 0.1428571428469073;
  p = p * z + 0.19999999999995646;
  p = p * z - 0.3333333333333333;
  double a = r + r * (z * p);
  if (reduce) a += 0.25 * kPi;
  if (swap) a = 0.5 * kPi - a;
  if (x < 0.0) a = kPi - a;
  return std::copysign(a, y);
}

}  // namespace rbcflow::membrane
