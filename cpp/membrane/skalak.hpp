// Skalak strain energy of one linear triangle (Kruger 2011, appendix C), kernel body.
#pragma once
#include <cstdint>

#include "membrane/params.hpp"
#include "membrane/triangle_frame.hpp"

namespace rbcflow::membrane {

// Skalak: w = c_shear (I1^2 + 2 I1 - 2 I2) + c_area I2^2 per unit reference area;
// neo-Hookean (neo_hookean = true): w = c_shear (I1 - 1 + 1/(I2 + 1)).
struct SkalakCoeffs {
  double c_shear, c_area;
  bool neo_hookean = false;
};
SkalakCoeffs skalak_coeffs(SkalakForm form, double kS, double kalpha);

// dW/dG (s00, s01, s11) of one triangle of reference area area0 with right Cauchy-Green tensor
// g; returns its energy and (inv, nullable) its invariants (I1, I2). (Scalars, not the
// TriangleRef: inside a SIMD loop a struct passed by reference stays an array of structs.)
// Neo = 0 or 1 fixes the form at compile time, which the SIMD loop needs (GCC 12 does not
// vectorise a select on a loop-invariant flag); -1 reads k.neo_hookean.
template <int Neo = -1>
RBCFLOW_MEMBRANE_INLINE double skalak_stress(const double* g, double area0, const SkalakCoeffs& k,
                                             double* S, double* inv) {
  const bool neo_hookean = Neo < 0 ? k.neo_hookean : Neo == 1;
  const double detG = g[0] * g[2] - g[1] * g[1];
  const double I1 = g[0] + g[2] - 2.0;
  const double I2 = detG - 1.0;
  // dW/dG = A0 (w_1 dI1/dG + w_2 dI2/dG), dI1/dG = Id, dI2/dG = cof(G) (symmetric 2x2)
  const double J2 = I2 + 1.0;  // (area ratio)^2
  const double w1 = neo_hookean ? k.c_shear : k.c_shear * (2.0 * I1 + 2.0);
  const double w2 = neo_hookean ? -k.c_shear / (J2 * J2) : -2.0 * k.c_shear + 2.0 * k.c_area * I2;
  S[0] = area0 * (w1 + w2 * g[2]);
  S[1] = -area0 * w2 * g[1];
  S[2] = area0 * (w1 + w2 * g[0]);
  if (inv) {
    inv[0] = I1;
    inv[1] = I2;
  }
  if (neo_hookean) return area0 * k.c_shear * (I1 - 1.0 + 1.0 / J2);
  return area0 * (k.c_shear * (I1 * I1 + 2.0 * I1 - 2.0 * I2) + k.c_area * I2 * I2);
}

// Kernel body for triangle t: writes its three vertex forces into f9 (vertex-major, 9 doubles),
// returns the triangle's energy; inv (nullable) receives (I1, I2).
inline double skalak_triangle(const double* x, const std::int32_t* tri, const TriangleRef& r,
                              const SkalakCoeffs& k, double* f9, double* inv) {
  double f0[3], f1[3], g[3], S[3];
  deformation_gradient(x, tri[0], tri[1], tri[2], r, f0, f1);
  cauchy_green(f0, f1, g);
  const double energy = skalak_stress(g, r.area0, k, S, inv);
  forces_from_dWdG(f0, f1, S, r.inv00, r.inv01, r.inv11, f9);
  return energy;
}

}  // namespace rbcflow::membrane
