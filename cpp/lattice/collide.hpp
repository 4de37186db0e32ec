// Kernel body: BGK or TRT collision with Guo forcing at one node.
//
// Populations are stored shifted, h_q = f_q - w_q (so that float32 keeps the small deviations
// from the rest state accurately); rho = 1 + sum h, momentum = sum h c. The body works on 19 slot
// pointers, one per direction, as the AA pattern sees them (lattice.hpp): in a Swap::Local step it
// reads population q of node k from slot[q][k] and writes the post-collision one to
// slot[opp(q)][k]; in a Swap::Stream step it reads from slot[opp(q)][k] and writes to slot[q][k]
// (the launcher points slot[s] at direction s's array of the neighbour line x + c_s, shifted by
// c_s in z). Both kinds touch the same 19 addresses per node, so the SIMD launcher needs only 19
// pointers (not 19 in and 19 out: that doubled the address bookkeeping, which spilled).
// Returns |u|^2 for the stability check.
// No OpenMP, no allocation: a CPU launcher calls it over the nodes of a line, a GPU launcher can
// call it per thread.
#pragma once

#include <cstddef>

#include "lattice/d3q19.hpp"

// The node body must be inlined into the launcher's SIMD loop to vectorise across nodes.
#if defined(__GNUC__)
#define RBCFLOW_KERNEL_INLINE inline __attribute__((always_inline))
#else
#define RBCFLOW_KERNEL_INLINE inline
#endif

namespace rbcflow::lattice {

enum class Collision { BGK, TRT };
enum class Swap { Local, Stream };  // AA-pattern step kind: even (local) or odd (streaming)

// c_q . (x, y, z) over the non-zero components of c_q only: without -ffast-math the compiler may
// not drop a product with a zero component (0 * inf, signed zeros), but -0 + v = v and
// (+-1) * v = +-v are exact, so this folds to one add or none.
template <class T>
RBCFLOW_KERNEL_INLINE T lattice_dot(int q, T x, T y, T z) {
  using namespace d3q19;
  T r = T(-0.0);
  if (cx[q] != 0) r += T(cx[q]) * x;
  if (cy[q] != 0) r += T(cy[q]) * y;
  if (cz[q] != 0) r += T(cz[q]) * z;
  return r;
}

// Written over direction pairs (q, opp(q)) = (q, q + 1): the pair sum and difference give the
// moments and the even/odd (TRT) parts at once, and every per-node factor is hoisted out of the
// pair loop, about 200 flops per node. BGK is the case omega_minus = omega_plus, which the
// launcher passes; C only documents the intent at the call site.
template <Collision C, Swap S, class T>
RBCFLOW_KERNEL_INLINE T collide_node(T* const* slot, std::ptrdiff_t k, T Fx, T Fy, T Fz,
                                     T omega_plus, T omega_minus) {
  using namespace d3q19;
  static_assert(C == Collision::BGK || C == Collision::TRT);
  T h[Q];
#pragma GCC unroll 19
  for (int q = 0; q < Q; ++q) h[q] = slot[S == Swap::Local ? q : opp(q)][k];
  T sum[Q] = {}, dif[Q] = {};  // entries 1, 3, ..., 17: h_q + h_opp and h_q - h_opp
  T drho = h[0], jx = T(-0.0), jy = T(-0.0), jz = T(-0.0);  // -0: the first add folds away
#pragma GCC unroll 9
  for (int q = 1; q < Q; q += 2) {
    sum[q] = h[q] + h[q + 1];
    dif[q] = h[q] - h[q + 1];
    drho += sum[q];
    if (cx[q] != 0) jx += T(cx[q]) * dif[q];
    if (cy[q] != 0) jy += T(cy[q]) * dif[q];
    if (cz[q] != 0) jz += T(cz[q]) * dif[q];
  }
  const T rho = T(1) + drho;
  const T inv_rho = T(1) / rho;
  // Force-corrected velocity (Guo): u = (sum f c + F/2) / rho.
  const T ux = (jx + T(0.5) * Fx) * inv_rho;
  const T uy = (jy + T(0.5) * Fy) * inv_rho;
  const T uz = (jz + T(0.5) * Fz) * inv_rho;
  const T usq = ux * ux + uy * uy + uz * uz;
  const T uF = ux * Fx + uy * Fy + uz * Fz;
  const T g_plus = T(1) - T(0.5) * omega_plus;
  const T g_minus = T(1) - T(0.5) * omega_minus;
  // Even part of the equilibrium, w (drho + rho (4.5 (c.u)^2 - 1.5 u^2)), and of the Guo source,
  // w (9 (c.u)(c.F) - 3 u.F); odd parts 3 w rho (c.u) and 3 w (c.F).
  const T base_even = omega_plus * (drho - T(1.5) * rho * usq) - T(3) * g_plus * uF;
  const T k_cu2 = T(4.5) * omega_plus * rho;
  const T k_cucF = T(9) * g_plus;
  const T k_cu = T(3) * omega_minus * rho;
  const T k_cF = T(3) * g_minus;
  // h_q = (sum + dif)/2 and h_opp = (sum - dif)/2, so after the moments only the pair sums and
  // differences stay live (19 vectors instead of 37: no register spills with 32 SIMD registers):
  // h_q* = A + B, h_opp* = A - B with A = sum/2 + d_even, B = dif/2 + d_odd.
  const T keep_plus = T(0.5) - T(0.5) * omega_plus;
  const T keep_minus = T(0.5) - T(0.5) * omega_minus;
  h[0] = h[0] + T(w[0]) * base_even - omega_plus * h[0];
  const T w1 = T(w[1]), w2 = T(w[7]);
  const T base_even_1 = w1 * base_even, base_even_2 = w2 * base_even;
  const T k_cu2_1 = w1 * k_cu2, k_cu2_2 = w2 * k_cu2;
  const T k_cucF_1 = w1 * k_cucF, k_cucF_2 = w2 * k_cucF;
  const T k_cu_1 = w1 * k_cu, k_cu_2 = w2 * k_cu;
  const T k_cF_1 = w1 * k_cF, k_cF_2 = w2 * k_cF;
#pragma GCC unroll 9
  for (int q = 1; q < Q; q += 2) {
    const T cu = lattice_dot(q, ux, uy, uz);
    const T cF = lattice_dot(q, Fx, Fy, Fz);
    // w_q is 1/18 on the axes and 1/36 on the diagonals: the products with w_q are hoisted.
    const bool axis = q < 7;
    const T a = (axis ? base_even_1 : base_even_2) + keep_plus * sum[q] +
                (axis ? k_cu2_1 : k_cu2_2) * (cu * cu) + (axis ? k_cucF_1 : k_cucF_2) * (cu * cF);
    const T b = (axis ? k_cu_1 : k_cu_2) * cu + (axis ? k_cF_1 : k_cF_2) * cF + keep_minus * dif[q];
    // Stored at once (every load is done): fewer values live at a time than with a final
    // store loop, which matters with AVX2's 16 vector registers.
    slot[S == Swap::Local ? opp(q) : q][k] = a + b;
    slot[S == Swap::Local ? opp(q + 1) : q + 1][k] = a - b;
  }
  slot[S == Swap::Local ? opp(0) : 0][k] = h[0];
  return usq;
}

// Shifted equilibrium h_q^eq = f_q^eq - w_q at density rho and velocity u (no force).
inline double shifted_equilibrium(int q, double rho, double ux, double uy, double uz) {
  using namespace d3q19;
  const double cu = cx[q] * ux + cy[q] * uy + cz[q] * uz;
  const double usq = ux * ux + uy * uy + uz * uz;
  return w[q] * ((rho - 1.0) + rho * (3.0 * cu + 4.5 * cu * cu - 1.5 * usq));
}

}  // namespace rbcflow::lattice
