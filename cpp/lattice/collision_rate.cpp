#include "lattice/collision_rate.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include "common/aligned.hpp"
#include "common/launch.hpp"
#include "lattice/collide_launch.hpp"

namespace rbcflow::lattice {

namespace {
template <Collision C, class T>
double sweep_pairs(std::int64_t nodes, int repeats, bool serial) {
  using d3q19::Q;
  // The lattice's run length (Lattice::kChunk: 32 vectors of 512 bits).
  constexpr std::int64_t kRun = 32 * (64 / std::int64_t(sizeof(T)));
  // Each direction's array on a cache line and 192 bytes past a page multiple from the next
  // (no 4K aliasing between the directions), as in the lattice.
  constexpr std::int64_t page = 4096 / sizeof(T), shift = 192 / sizeof(T);
  const std::int64_t stride = (nodes + page - 1) / page * page + shift;
  std::vector<T, AlignedAllocator<T>> f(static_cast<std::size_t>(Q * stride));
  T* pf = f.data();
  // Small deviations from rest, first touched by the partition that sweeps them; every value
  // stays a normal number (no denormal slow path), and the relaxation keeps them bounded.
  launch(nodes, [=](index_t i) {
    for (int q = 0; q < Q; ++q)
      pf[q * stride + i] = T(1e-3 * std::sin(0.37 * double(i) + 1.3 * q));
  });
  const std::int64_t runs = (nodes + kRun - 1) / kRun;
  // tau = 1 (TRT: the magic parameter 3/16); the rates do not change the arithmetic.
  const T op = T(1.0), om = C == Collision::TRT ? T(1.0 / (0.5 + 0.1875 / 0.5)) : T(1.0);
  double best = 1e300;
  T sink = 0;
  for (int r = 0; r < repeats; ++r) {
    const double t0 = omp_get_wtime();
#pragma omp parallel reduction(+ : sink) if (!serial)
    {
      std::vector<T> usq(static_cast<std::size_t>(kRun));
      T* u = usq.data();
      auto sweep = [&](auto kind) {
        constexpr Swap S = decltype(kind)::value;
#pragma omp for schedule(static)
        for (std::int64_t c = 0; c < runs; ++c) {
          T* slot[Q];
          for (int q = 0; q < Q; ++q) slot[q] = pf + q * stride + c * kRun;
          const std::int64_t len = std::min(kRun, nodes - c * kRun);
          collide_range_uniform_unforced<C, S, T>(slot, 0, len, op, om, u);
          sink += u[0];  // |u|^2 >= 0, or NaN
        }
      };
      sweep(std::integral_constant<Swap, Swap::Local>{});
      sweep(std::integral_constant<Swap, Swap::Stream>{});
    }
    best = std::min(best, 0.5 * (omp_get_wtime() - t0));
  }
  if (!std::isfinite(double(sink))) throw std::runtime_error("collision_sweep_seconds: non-finite populations");
  return best;
}
}  // namespace

template <class T>
double collision_sweep_seconds(std::int64_t nodes, Collision c, int repeats, bool serial) {
  if (nodes < 1 || repeats < 1)
    throw std::invalid_argument("collision_sweep_seconds: nodes and repeats must be >= 1");
  return c == Collision::TRT ? sweep_pairs<Collision::TRT, T>(nodes, repeats, serial)
                             : sweep_pairs<Collision::BGK, T>(nodes, repeats, serial);
}

template double collision_sweep_seconds<float>(std::int64_t, Collision, int, bool);
template double collision_sweep_seconds<double>(std::int64_t, Collision, int, bool);

}  // namespace rbcflow::lattice
