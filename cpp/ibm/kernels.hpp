// Peskin's regularised delta functions (1D factors phi; the 3D weight is phi(dx) phi(dy) phi(dz)).
// Formulas: Peskin, Acta Numerica 11 (2002) 479 (2- and 4-point); Roma, Peskin & Berger,
// J. Comput. Phys. 153 (1999) 509 (3-point). Lattice units, dx = 1.
#pragma once
#include <cmath>
#include <cstdint>

namespace rbcflow::ibm {

enum class Kernel { Peskin2 = 2, Peskin3 = 3, Peskin4 = 4 };

// Number of lattice nodes per direction the kernel touches; its support is |r| < width/2.
constexpr int kernel_width(Kernel k) { return static_cast<int>(k); }
constexpr double kernel_half_width(Kernel k) { return 0.5 * static_cast<int>(k); }

// Linear hat: the only kernel with support 2 that has zero first moment.
inline double phi_peskin2(double r) {
  const double a = std::fabs(r);
  return a < 1.0 ? 1.0 - a : 0.0;
}

// Roma-Peskin-Berger: zeroth and first moments plus sum phi^2 = 1/2 on three nodes.
inline double phi_peskin3(double r) {
  const double a = std::fabs(r);
  if (a <= 0.5) return (1.0 + std::sqrt(1.0 - 3.0 * a * a)) / 3.0;
  if (a < 1.5) {
    const double s = -2.0 + 6.0 * a - 3.0 * a * a;
    return (5.0 - 3.0 * a - std::sqrt(s > 0.0 ? s : 0.0)) / 6.0;
  }
  return 0.0;
}

// Peskin's cosine-free 4-point kernel: moments 0 and 1, the even-odd condition and
// sum phi^2 = 3/8 on four nodes.
inline double phi_peskin4(double r) {
  const double a = std::fabs(r);
  if (a <= 1.0) return (3.0 - 2.0 * a + std::sqrt(1.0 + 4.0 * a - 4.0 * a * a)) / 8.0;
  if (a < 2.0) {
    const double s = -7.0 + 12.0 * a - 4.0 * a * a;
    return (5.0 - 2.0 * a - std::sqrt(s > 0.0 ? s : 0.0)) / 8.0;
  }
  return 0.0;
}

inline double phi(Kernel k, double r) {
  switch (k) {
    case Kernel::Peskin2:
      return phi_peskin2(r);
    case Kernel::Peskin3:
      return phi_peskin3(r);
    case Kernel::Peskin4:
      return phi_peskin4(r);
  }
  return 0.0;
}

// The first node index (unwrapped) of the kernel's support around coordinate x, such that the
// nodes first, first+1, ..., first+width-1 are all nodes with |x - j| < width/2 (plus, at exact
// half-integer distances, a node of weight zero).
inline std::int64_t support_first(Kernel k, double x) {
  return static_cast<std::int64_t>(std::floor(x - kernel_half_width(k))) + 1;
}

// The 1D weights of one coordinate: w[m] = phi(x - (first + m)), m < width. Returns first.
// Every step evaluates them for each vertex and axis, so they come in closed form: the nodes of
// one support sit at distances t + integer from x, and for the 3- and 4-point kernels all their
// branches share one square root (1 - 3t^2, resp. 1 + 4t - 4t^2). Equal to phi() to rounding
// (tests/test_ibm.py).
inline std::int64_t weights_1d(Kernel k, double x, double* w) {
  const std::int64_t first = support_first(k, x);
  switch (k) {
    case Kernel::Peskin2: {
      const double t = x - static_cast<double>(first);  // in [0, 1)
      w[0] = 1.0 - t;
      w[1] = t;
      break;
    }
    case Kernel::Peskin3: {
      const double t = x - static_cast<double>(first + 1);  // in [-1/2, 1/2)
      const double s = 1.0 - 3.0 * t * t;
      const double q = std::sqrt(s > 0.0 ? s : 0.0);
      w[0] = (2.0 - 3.0 * t - q) / 6.0;  // distance 1 + t
      w[1] = (1.0 + q) / 3.0;            // distance |t|
      w[2] = (2.0 + 3.0 * t - q) / 6.0;  // distance 1 - t
      break;
    }
    case Kernel::Peskin4: {
      const double t = x - static_cast<double>(first + 1);  // in [0, 1)
      const double s = 1.0 + 4.0 * t - 4.0 * t * t;
      const double q = std::sqrt(s > 0.0 ? s : 0.0);
      w[0] = (3.0 - 2.0 * t - q) / 8.0;  // distance 1 + t
      w[1] = (3.0 - 2.0 * t + q) / 8.0;  // distance t
      w[2] = (1.0 + 2.0 * t + q) / 8.0;  // distance 1 - t
      w[3] = (1.0 + 2.0 * t - q) / 8.0;  // distance 2 - t
      break;
    }
  }
  return first;
}

}  // namespace rbcflow::ibm
