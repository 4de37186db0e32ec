// The membrane's kernel bodies must be inlined into the SIMD loops of Membrane::step_forces,
// which vectorise across triangles and edges.
#pragma once

#if defined(__GNUC__)
#define RBCFLOW_MEMBRANE_INLINE inline __attribute__((always_inline))
#else
#define RBCFLOW_MEMBRANE_INLINE inline
#endif
