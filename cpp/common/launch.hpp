// Launchers: run a kernel body (a plain function of one index) over a range.
// Kernel bodies never contain OpenMP or Python; a CUDA launcher can call the same bodies later.
#pragma once
#include <omp.h>

#include <cstdint>

namespace rbcflow {

using index_t = std::int64_t;

// Calls body(i) for i in [0, n) on the OpenMP team, static schedule (deterministic partition).
// Inside an active parallel region (the coupled solver runs the membrane on one thread of its
// team while the others sweep the fluid) the loop runs on the calling thread alone.
template <class Body>
inline void launch(index_t n, Body&& body) {
#pragma omp parallel for schedule(static) if (!omp_in_parallel())
  for (index_t i = 0; i < n; ++i) body(i);
}

// Serial launcher, for kernels whose bodies scatter into shared memory (e.g. per-triangle force
// assembly) where a fixed order keeps results bit-reproducible.
template <class Body>
inline void launch_serial(index_t n, Body&& body) {
  for (index_t i = 0; i < n; ++i) body(i);
}

// One fork/join for several loops: on small meshes and lattices the fork and join of a parallel
// region per loop cost as much as the loop. Inside the region, team_for splits a loop over the
// team with the same static partition as launch (a barrier at its end); team_for_nowait lets
// the threads go on to the next loop, for loops that do not depend on each other.
// A region opened inside an active one runs on the calling thread alone, whatever the
// runtime's nesting setting.
template <class Region>
inline void parallel_region(Region&& region) {
#pragma omp parallel if (!omp_in_parallel())
  region();
}

// Inside a parallel region: this thread's number and the team's size (0 and 1 outside one).
inline int thread_num() { return omp_get_thread_num(); }
inline int team_size() { return omp_get_num_threads(); }

template <class Body>
inline void team_for(index_t n, Body&& body) {
#pragma omp for schedule(static)
  for (index_t i = 0; i < n; ++i) body(i);
}

template <class Body>
inline void team_for_nowait(index_t n, Body&& body) {
#pragma omp for schedule(static) nowait
  for (index_t i = 0; i < n; ++i) body(i);
}

}  // namespace rbcflow
