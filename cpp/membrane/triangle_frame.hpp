// The fixed reference frame of one linear triangle and its deformation gradient.
//
// Reference edges X1-X0, X2-X0 in the triangle's own orthonormal 2D frame are the columns of
// Dm = [[a, b1], [0, b2]]. The in-plane deformation gradient is F = [x1-x0, x2-x0] Dm^-1 (3x2),
// G = F^T F the right Cauchy-Green tensor in the reference frame (invariant under rigid motions
// of the current triangle), and for any energy density with first Piola tensor P = dW/dF the
// vertex gradients are dW/d[x1-x0, x2-x0] = P Dm^-T.
#pragma once
#include <cmath>
#include <cstdint>

#include "membrane/inline.hpp"

namespace rbcflow::membrane {

struct TriangleRef {
  double inv00, inv01, inv11;  // Dm^-1 (upper triangular: inv10 = 0)
  double area0;                // reference area A0
};

inline TriangleRef triangle_reference(const double* X0, const double* X1, const double* X2) {
  double e1[3], e2[3];
  for (int c = 0; c < 3; ++c) {
    e1[c] = X1[c] - X0[c];
    e2[c] = X2[c] - X0[c];
  }
  const double a = std::sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
  const double b1 = (e2[0] * e1[0] + e2[1] * e1[1] + e2[2] * e1[2]) / a;
  double p[3];
  for (int c = 0; c < 3; ++c) p[c] = e2[c] - b1 * e1[c] / a;
  const double b2 = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
  TriangleRef r;
  r.inv00 = 1.0 / a;
  r.inv01 = -b1 / (a * b2);
  r.inv11 = 1.0 / b2;
  r.area0 = 0.5 * a * b2;
  return r;
}

// Deformation gradient columns f0, f1 (3 each) of triangle (i0, i1, i2) at positions x.
inline void deformation_gradient(const double* x, std::int32_t i0, std::int32_t i1, std::int32_t i2,
                                 const TriangleRef& r, double* f0, double* f1) {
  for (int c = 0; c < 3; ++c) {
    const double u1 = x[3 * i1 + c] - x[3 * i0 + c];
    const double u2 = x[3 * i2 + c] - x[3 * i0 + c];
    f0[c] = u1 * r.inv00;
    f1[c] = u1 * r.inv01 + u2 * r.inv11;
  }
}

// Right Cauchy-Green G = F^T F as (g00, g01, g11).
RBCFLOW_MEMBRANE_INLINE void cauchy_green(const double* f0, const double* f1, double* g) {
  g[0] = f0[0] * f0[0] + f0[1] * f0[1] + f0[2] * f0[2];
  g[1] = f0[0] * f1[0] + f0[1] * f1[1] + f0[2] * f1[2];
  g[2] = f1[0] * f1[0] + f1[1] * f1[1] + f1[2] * f1[2];
}

// Vertex forces -dW/dx_k (9 doubles, vertex-major) from the symmetric 2x2 tensor S = dW/dG
// (s00, s01, s11), i.e. P = dW/dF = 2 F S. For the viscous virtual work, S = A0 tau_v / 2.
// The reference frame's Dm^-1 entries come as scalars (see skalak_stress).
RBCFLOW_MEMBRANE_INLINE void forces_from_dWdG(const double* f0, const double* f1, const double* S,
                                              double inv00, double inv01, double inv11,
                                              double* f9) {
  for (int c = 0; c < 3; ++c) {
    const double P0 = 2.0 * (f0[c] * S[0] + f1[c] * S[1]);
    const double P1 = 2.0 * (f0[c] * S[1] + f1[c] * S[2]);
    const double g1 = P0 * inv00 + P1 * inv01;  // dW/d(x1 - x0)
    const double g2 = P1 * inv11;               // dW/d(x2 - x0)
    f9[0 + c] = g1 + g2;
    f9[3 + c] = -g1;
    f9[6 + c] = -g2;
  }
}

}  // namespace rbcflow::membrane
