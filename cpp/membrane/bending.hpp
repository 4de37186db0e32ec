// Dihedral bending energy W_B = (sqrt(3)/2) kB (theta - theta0)^2 of one edge, kernel body.
//
// Edge (a, b); c is the vertex opposite in the triangle that runs a -> b (normal N1, outward),
// d the vertex opposite in the triangle that runs b -> a (normal N2). With e = (b - a)/|b - a|,
// theta = atan2((n1 x n2) . e, n1 . n2): positive where the surface is convex (outward bulge).
// Exact gradient: moving c along n1 rotates triangle 1 about the edge by -|b-a| / |N1| per unit
// length, and a displacement of the edge is split between a and b by the foot point of c:
//   dtheta/dc = -|ab| N1/|N1|^2,             dtheta/dd = -|ab| N2/|N2|^2,
//   dtheta/da = ((b-c).e) N1/|N1|^2 + ((b-d).e) N2/|N2|^2,
//   dtheta/db = ((c-a).e) N1/|N1|^2 + ((d-a).e) N2/|N2|^2.
#pragma once
#include <cmath>
#include <cstdint>

#include "membrane/angle.hpp"
#include "membrane/inline.hpp"

namespace rbcflow::membrane {

RBCFLOW_MEMBRANE_INLINE void cross3(const double* u, const double* v, double* w) {
  w[0] = u[1] * v[2] - u[2] * v[1];
  w[1] = u[2] * v[0] - u[0] * v[2];
  w[2] = u[0] * v[1] - u[1] * v[0];
}
RBCFLOW_MEMBRANE_INLINE double dot3(const double* u, const double* v) {
  return u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
}

// Signed dihedral angle of edge (a, b) with opposite vertices (c, d); grad (nullable, 12 doubles,
// order a, b, c, d) receives dtheta/dx.
// The body works on the four vertices' coordinates (the SIMD path of Membrane::step_forces
// stages them per block of edges).
RBCFLOW_MEMBRANE_INLINE double dihedral_angle_at(const double* xa, const double* xb,
                                                 const double* xc, const double* xd,
                                                 double* grad) {
  double ab[3], ac[3], ad[3], bd[3];
  for (int k = 0; k < 3; ++k) {
    ab[k] = xb[k] - xa[k];
    ac[k] = xc[k] - xa[k];
    ad[k] = xd[k] - xa[k];
    bd[k] = xd[k] - xb[k];
  }
  double N1[3], N2[3], m[3];
  cross3(ab, ac, N1);  // (b - a) x (c - a)
  cross3(bd, ab, N2);  // (a - b) x (d - b) = (d - b) x (b - a)
  const double len = std::sqrt(dot3(ab, ab));
  const double n1n1 = dot3(N1, N1), n2n2 = dot3(N2, N2);
  cross3(N1, N2, m);
  // atan2 is scale-free, so the unnormalised normals do.
  const double theta = atan2_poly(dot3(m, ab) / len, dot3(N1, N2));
  if (grad) {
    // One division per factor, not per component (divisions dominate the vectorised edge loop).
    const double inv_len = 1.0 / len, inv_n1 = 1.0 / n1n1, inv_n2 = 1.0 / n2n2;
    const double e[3] = {ab[0] * inv_len, ab[1] * inv_len, ab[2] * inv_len};
    const double ca = dot3(ac, e), da = dot3(ad, e);  // feet of c and d measured from a
    const double cb = len - ca, db = len - da;        // (b - c).e, (b - d).e
    for (int k = 0; k < 3; ++k) {
      const double u1 = N1[k] * inv_n1, u2 = N2[k] * inv_n2;
      grad[0 + k] = cb * u1 + db * u2;
      grad[3 + k] = ca * u1 + da * u2;
      grad[6 + k] = -len * u1;
      grad[9 + k] = -len * u2;
    }
  }
  return theta;
}

inline double dihedral_angle(const double* x, std::int32_t a, std::int32_t b, std::int32_t c,
                             std::int32_t d, double* grad) {
  return dihedral_angle_at(x + 3 * a, x + 3 * b, x + 3 * c, x + 3 * d, grad);
}

// Kernel body for one edge: forces on (a, b, c, d) into f12 from their coordinates, returns the
// edge's energy.
RBCFLOW_MEMBRANE_INLINE double bending_edge_at(const double* xa, const double* xb,
                                               const double* xc, const double* xd,
                                               double theta0, double kB, double* f12,
                                               double* theta_out) {
  double g[12];
  const double theta = dihedral_angle_at(xa, xb, xc, xd, g);
  const double dth = theta - theta0;
  const double coef = -std::sqrt(3.0) * kB * dth;  // -dW/dtheta
  for (int k = 0; k < 12; ++k) f12[k] = coef * g[k];
  if (theta_out) *theta_out = theta;
  return 0.5 * std::sqrt(3.0) * kB * dth * dth;
}

inline double bending_edge(const double* x, const std::int32_t* edge, const std::int32_t* opp,
                           double theta0, double kB, double* f12, double* theta_out) {
  return bending_edge_at(x + 3 * edge[0], x + 3 * edge[1], x + 3 * opp[0], x + 3 * opp[1],
                         theta0, kB, f12, theta_out);
}

}  // namespace rbcflow::membrane
