// SIMD launchers of the collision body (collide.hpp) over the nodes [k_begin, k_end) of a run:
// the per-node relaxation rates or one phase's two rates as scalars, the force read or taken as
// +0. The lattice's steps call them on their runs; collision_rate.cpp calls them alone, for the
// arithmetic floor of a step. Each node's slots are its own (AA pattern): no dependence between
// lanes. (The stability reduction stays in a separate loop: fused here, its three extra live
// vectors made the kernel spill, 2x slower.)
#pragma once

#include <cstddef>

#include "lattice/collide.hpp"

// On AVX-512 machines GCC still prefers 256-bit vectors by default; the collision is compute
// bound, and measured faster with full-width vectors in both precisions and both step kinds
// (float32 streaming step in cache: 204 -> 234 MLUPS per thread, although every shifted 64-byte
// access then straddles two cache lines), so ask for them.
#if defined(__AVX512F__) && defined(__GNUC__) && !defined(__clang__)
#define RBCFLOW_WIDE_SIMD __attribute__((target("prefer-vector-width=512")))
#else
#define RBCFLOW_WIDE_SIMD
#endif

namespace rbcflow::lattice {

template <Collision C, Swap S, class T>
RBCFLOW_WIDE_SIMD void collide_range(T* const* slot, std::ptrdiff_t k_begin,
                                            std::ptrdiff_t k_end, const T* fx, const T* fy,
                                            const T* fz, const T* op, const T* om, T* usq) {
#pragma omp simd
  for (std::ptrdiff_t k = k_begin; k < k_end; ++k)
    usq[k] = collide_node<C, S, T>(slot, k, fx[k], fy[k], fz[k], op[k], om[k]);
}

// The same with the force a constant +0: the node body's arithmetic on it is unchanged (no
// -ffast-math, so nothing that involves it is dropped), only the force's loads go.
template <Collision C, Swap S, class T>
RBCFLOW_WIDE_SIMD void collide_range_unforced(T* const* slot, std::ptrdiff_t k_begin,
                                                     std::ptrdiff_t k_end, const T* op,
                                                     const T* om, T* usq) {
#pragma omp simd
  for (std::ptrdiff_t k = k_begin; k < k_end; ++k)
    usq[k] = collide_node<C, S, T>(slot, k, T(0), T(0), T(0), op[k], om[k]);
}

// A run in one phase: its two rates as scalars.
template <Collision C, Swap S, class T>
RBCFLOW_WIDE_SIMD void collide_range_uniform(T* const* slot, std::ptrdiff_t k_begin,
                                                    std::ptrdiff_t k_end, const T* fx,
                                                    const T* fy, const T* fz, T op, T om,
                                                    T* usq) {
#pragma omp simd
  for (std::ptrdiff_t k = k_begin; k < k_end; ++k)
    usq[k] = collide_node<C, S, T>(slot, k, fx[k], fy[k], fz[k], op, om);
}
template <Collision C, Swap S, class T>
RBCFLOW_WIDE_SIMD void collide_range_uniform_unforced(T* const* slot,
                                                             std::ptrdiff_t k_begin,
                                                             std::ptrdiff_t k_end, T op, T om,
                                                             T* usq) {
#pragma omp simd
  for (std::ptrdiff_t k = k_begin; k < k_end; ++k)
    usq[k] = collide_node<C, S, T>(slot, k, T(0), T(0), T(0), op, om);
}

}  // namespace rbcflow::lattice
