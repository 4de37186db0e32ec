// Standard Linear Solid membrane viscosity of one triangle (MODEL.md section 5), kernel body.
//
// State per triangle (7 doubles): E_prev (xx, xy, yy), T_dev (xx, xy, yy), p, all in the
// triangle's fixed reference frame; E = (G - I)/2 the Green strain. Backward Euler:
//   Edot = (E - E_prev)/dt,
//   T_dev <- (T_dev + 2 k' dt Edot_dev) / (1 + k' dt / mu_s),   p <- (p + k' dt tr Edot) / (1 + k' dt / mu_d),
// tau_v = T_dev + p I, nodal forces by virtual work F_k = -A0 tau_v : dE/dx_k.
#pragma once
#include <cstdint>

#include "membrane/triangle_frame.hpp"

namespace rbcflow::membrane {

constexpr int kViscousState = 7;

struct ViscousCoeffs {
  double k_prime, mu_s, mu_d;
};

RBCFLOW_MEMBRANE_INLINE void green_strain(const double* g, double* E) {
  E[0] = 0.5 * (g[0] - 1.0);
  E[1] = 0.5 * g[1];
  E[2] = 0.5 * (g[2] - 1.0);
}

// Advances the state s (7 doubles) by dt for a triangle with right Cauchy-Green tensor g and ADDS
// the viscous dW/dG-equivalent (A0 tau_v / 2) into S.
// MuS, MuD = 0 or 1 state at compile time whether mu_s, mu_d > 0 (for the SIMD loop, as
// skalak_stress's Neo); -1 tests the coefficients.
template <int MuS = -1, int MuD = -1>
RBCFLOW_MEMBRANE_INLINE void sls_stress_step(const double* g, double area0,
                                             const ViscousCoeffs& k, double dt, double* s,
                                             double* S) {
  const bool has_mu_s = MuS < 0 ? k.mu_s > 0.0 : MuS == 1;
  const bool has_mu_d = MuD < 0 ? k.mu_d > 0.0 : MuD == 1;
  double E[3];
  green_strain(g, E);
  // Reciprocals: divisions dominate the vectorised triangle loop (with the solver's dt = 1 the
  // strain rate is exact either way).
  const double inv_dt = 1.0 / dt;
  const double ed[3] = {(E[0] - s[0]) * inv_dt, (E[1] - s[1]) * inv_dt, (E[2] - s[2]) * inv_dt};
  const double tr = ed[0] + ed[2];
  const double kdt = k.k_prime * dt;
  // mu = 0: the dashpot offers no resistance and the Maxwell branch carries no tension.
  if (has_mu_s) {
    const double inv_den = 1.0 / (1.0 + kdt / k.mu_s);
    s[3] = (s[3] + 2.0 * kdt * (ed[0] - 0.5 * tr)) * inv_den;
    s[4] = (s[4] + 2.0 * kdt * ed[1]) * inv_den;
    s[5] = (s[5] + 2.0 * kdt * (ed[2] - 0.5 * tr)) * inv_den;
  } else {
    s[3] = s[4] = s[5] = 0.0;
  }
  s[6] = has_mu_d ? (s[6] + kdt * tr) / (1.0 + kdt / k.mu_d) : 0.0;
  s[0] = E[0];
  s[1] = E[1];
  s[2] = E[2];
  // d(tau:E)/dG = tau/2, so S = A0 tau / 2 in forces_from_dWdG.
  const double h = 0.5 * area0;
  S[0] += h * (s[3] + s[6]);
  S[1] += h * s[4];
  S[2] += h * (s[5] + s[6]);
}

// Advances the state s (7 doubles) by dt at positions x and writes the viscous forces into f9.
inline void sls_triangle(const double* x, const std::int32_t* tri, const TriangleRef& r,
                         const ViscousCoeffs& k, double dt, double* s, double* f9) {
  double f0[3], f1[3], g[3];
  deformation_gradient(x, tri[0], tri[1], tri[2], r, f0, f1);
  cauchy_green(f0, f1, g);
  double S[3] = {0.0, 0.0, 0.0};
  sls_stress_step(g, r.area0, k, dt, s, S);
  forces_from_dWdG(f0, f1, S, r.inv00, r.inv01, r.inv11, f9);
}

}  // namespace rbcflow::membrane
