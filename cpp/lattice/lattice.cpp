#include "lattice/lattice.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <thread>
#include <type_traits>

#include "lattice/collide_launch.hpp"
#include "lattice/launch_lines.hpp"

namespace rbcflow::lattice {

using namespace d3q19;

namespace {
// Distance between the arrays of two directions. With n a multiple of 512 (N = 128: n = 2^21)
// the 19 arrays would start at the same offset within a 4 KiB page, and the loads of one node
// would falsely depend on the stores to the same page offset of another direction (4K aliasing);
// padding makes the distance 192 bytes beyond a page multiple, so 18 strides never wrap to 0.
template <class T>
std::int64_t padded_stride_t(std::int64_t n) {
  constexpr std::int64_t page = 4096 / sizeof(T), shift = 192 / sizeof(T);
  const std::int64_t pad = ((shift - n) % page + page) % page;
  return n + pad;
}
}  // namespace

template <class T>
Lattice<T>::Lattice(int nx, int ny, int nz, Collision c, double magic)
    : nx_(nx),
      ny_(ny),
      nz_(nz),
      n_(std::int64_t(nx) * ny * nz),
      lz_(std::int64_t(nz) + 1),
      head_(kVec),
      // kVec positions of slack after the last line too: a ghost's neighbour in z is one beyond.
      stride_(padded_stride_t<T>(head_ + std::int64_t(nx) * ny * lz_ + kVec)),
      storage_stride_(padded_stride_t<T>(n_)),
      // force and phase beyond 8 MiB, four times a core's L2 cache here
      prefetch_inputs_(n_ * (3 * std::int64_t(sizeof(T)) + 1) > (std::int64_t(8) << 20)),
      prefetch_rows_(std::int64_t(d3q19::Q) * stride_ * std::int64_t(sizeof(T)) > (std::int64_t(16) << 20)),
      collision_(c),
      magic_(magic) {
  force_n_ = nx;
  if (nx < 1 || ny < 1 || nz < 1) throw std::invalid_argument("lattice sizes must be >= 1");
  if (!(magic > 0.0)) throw std::invalid_argument("TRT magic parameter must be > 0");
  f_.assign(static_cast<std::size_t>(stride_) * Q, T(0));
  force_.assign(static_cast<std::size_t>(n_) * 3, T(0));
  phase_.assign(static_cast<std::size_t>(n_), 0);
  for (int p = 0; p < 256; ++p) set_tau(p, 1.0);
}

template <class T>
void Lattice<T>::set_tau(int phase, double tau) {
  if (phase < 0 || phase > 255) throw std::invalid_argument("phase must be in [0, 255]");
  if (!(tau > 0.5)) throw std::invalid_argument("tau must be > 1/2");
  tau_[phase] = tau;
  omega_plus_[phase] = T(1.0 / tau);
  // TRT: (tau+ - 1/2)(tau- - 1/2) = Lambda; for BGK the odd rate equals the even one.
  const double tau_minus = 0.5 + magic_ / (tau - 0.5);
  omega_minus_[phase] = collision_ == Collision::TRT ? T(1.0 / tau_minus) : T(1.0 / tau);
}

template <class T>
void Lattice<T>::set_walls_z(bool enabled, const double u_lo[3], const double u_hi[3]) {
  walls_ = enabled;
  for (int c = 0; c < 3; ++c) {
    u_lo_[c] = enabled ? u_lo[c] : 0.0;
    u_hi_[c] = enabled ? u_hi[c] : 0.0;
  }
  for (int q = 0; q < Q; ++q) {
    corr_lo_[q] = T(6.0 * w[q] * (cx[q] * u_lo_[0] + cy[q] * u_lo_[1] + cz[q] * u_lo_[2]));
    corr_hi_[q] = T(6.0 * w[q] * (cx[q] * u_hi_[0] + cy[q] * u_hi_[1] + cz[q] * u_hi_[2]));
  }
}

template <class T>
void Lattice<T>::init_equilibrium(double rho, const double u[3]) {
  for (int q = 0; q < Q; ++q) {
    const T h = T(shifted_equilibrium(q, rho, u[0], u[1], u[2]));
    T* fq = f_.data() + q * stride_;
    launch(stride_, [=](index_t i) { fq[i] = h; });  // the ghosts too: finite from the start
  }
  odd_ = false;
  time_step_ = 0;
}

template <class T>
void Lattice<T>::init_equilibrium_fields(const double* rho, const double* u) {
  T* f = f_.data();
  const std::int64_t n = stride_;
  launch(n_, [=](index_t i) {
    const std::int64_t p = node_pos(i);
    for (int q = 0; q < Q; ++q)
      f[q * n + p] = T(shifted_equilibrium(q, rho[i], u[3 * i], u[3 * i + 1], u[3 * i + 2]));
  });
  odd_ = false;
  time_step_ = 0;
}

template <class T>
T Lattice<T>::incoming(std::int64_t idx, int q) const {
  if (!odd_) return f_[q * stride_ + node_pos(idx)];
  const int k = static_cast<int>(idx % nz_);
  const std::int64_t ij = idx / nz_;
  const int j = static_cast<int>(ij % ny_);
  const int i = static_cast<int>(ij / ny_);
  if (walls_ && cz[q] == 1 && k == 0) return f_[q * stride_ + node_pos(idx)] + corr_lo_[q];
  if (walls_ && cz[q] == -1 && k == nz_ - 1) return f_[q * stride_ + node_pos(idx)] + corr_hi_[q];
  int kk = k - cz[q];
  kk = kk < 0 ? kk + nz_ : (kk >= nz_ ? kk - nz_ : kk);
  const std::int64_t src = spos(line_of(wrap_x(i - cx[q]), wrap_y(j - cy[q]))) + kk;
  return f_[opp(q) * stride_ + src];
}

template <class T>
void Lattice<T>::node_macroscopic(std::int64_t idx, double& rho, double u[3]) const {
  double drho = 0, jx = 0, jy = 0, jz = 0;
  auto add = [&](int q, double h) {
    drho += h;
    jx += cx[q] * h;
    jy += cy[q] * h;
    jz += cz[q] * h;
  };
  const std::int64_t p = node_pos(idx);
  if (!odd_) {
    for (int q = 0; q < Q; ++q) add(q, f_[q * stride_ + p]);
  } else {
    // The IBM interpolation calls this for support nodes every step: decompose the index and
    // find the neighbour lines once, not once per direction as incoming() does. (Between the
    // steps the ghosts are stale: the end nodes wrap or meet a wall here.)
    const int k = static_cast<int>(idx % nz_);
    const std::int64_t ij = idx / nz_;
    const int j = static_cast<int>(ij % ny_);
    const int i = static_cast<int>(ij / ny_);
    const int km = k == 0 ? nz_ - 1 : k - 1, kp = k == nz_ - 1 ? 0 : k + 1;
    for (int q = 0; q < Q; ++q) {
      if (walls_ && cz[q] == 1 && k == 0) {
        add(q, f_[q * stride_ + p] + corr_lo_[q]);
        continue;
      }
      if (walls_ && cz[q] == -1 && k == nz_ - 1) {
        add(q, f_[q * stride_ + p] + corr_hi_[q]);
        continue;
      }
      const int kk = cz[q] == 0 ? k : (cz[q] > 0 ? km : kp);
      const std::int64_t src = spos(line_of(wrap_x(i - cx[q]), wrap_y(j - cy[q]))) + kk;
      add(q, f_[opp(q) * stride_ + src]);
    }
  }
  rho = 1.0 + drho;
  const T* F = force_.data() + 3 * idx;
  u[0] = (jx + 0.5 * double(F[0])) / rho;
  u[1] = (jy + 0.5 * double(F[1])) / rho;
  u[2] = (jz + 0.5 * double(F[2])) / rho;
}

template <class T>
void Lattice<T>::line_velocity(int i, int j, int k0, int len, double* u) const {
  // Odd parity reads node x - c_q: the line's end nodes (k = 0, nz - 1) wrap or meet a wall (the
  // ghosts are filled only inside the streaming step), so they take the general path.
  int a = k0, b = k0 + len;
  if (odd_) {
    while (a < b && a == 0) {
      double rho;
      node_macroscopic(line_index(i, j) + a, rho, u + 3 * (a - k0));
      ++a;
    }
    while (b > a && b == nz_) {
      double rho;
      node_macroscopic(line_index(i, j) + b - 1, rho, u + 3 * (b - 1 - k0));
      --b;
    }
  }
  if (a >= b) return;
  const T* src[Q];
  for (int q = 0; q < Q; ++q) {
    src[q] = odd_ ? f_.data() + opp(q) * stride_ + spos(line_of(wrap_x(i - cx[q]), wrap_y(j - cy[q]))) -
                        cz[q]
                  : f_.data() + q * stride_ + spos(line_of(i, j));
  }
  const T* F = force_.data() + 3 * line_index(i, j);
  // Nodes c0 .. c0 + m - 1. The runs the interpolation asks for are 4-20 nodes long, so a
  // run goes in chunks of exactly 8 or 4 nodes (the last one overlapping the one before: those
  // nodes are computed twice, with the same bits), which the compiler turns into straight
  // vector code without remainder loops; runs shorter than 4 take the general loop.
  auto chunk = [&](int c0, auto m_tag) {
    constexpr int kMax = decltype(m_tag)::value;
    const int m = kMax > 0 ? kMax : std::min(64, b - c0);
    constexpr int kBuf = kMax > 0 ? kMax : 64;
    double drho[kBuf], jx[kBuf], jy[kBuf], jz[kBuf];
    for (int k = 0; k < m; ++k) drho[k] = jx[k] = jy[k] = jz[k] = 0.0;
    // Unrolled over q, so that the lattice velocities are constants and the vector loop runs
    // along k over contiguous populations (left to itself GCC vectorised across q, with gathers).
#pragma GCC unroll 19
    for (int q = 0; q < Q; ++q) {
      const T* h = src[q] + c0;
      const double ex = cx[q], ey = cy[q], ez = cz[q];
#pragma omp simd
      for (int k = 0; k < m; ++k) {
        const double v = double(h[k]);
        drho[k] += v;
        jx[k] += ex * v;
        jy[k] += ey * v;
        jz[k] += ez * v;
      }
    }
#pragma omp simd
    for (int k = 0; k < m; ++k) {
      const double rho = 1.0 + drho[k];
      const T* f = F + 3 * (c0 + k);
      double* out = u + 3 * (c0 + k - k0);
      out[0] = (jx[k] + 0.5 * double(f[0])) / rho;
      out[1] = (jy[k] + 0.5 * double(f[1])) / rho;
      out[2] = (jz[k] + 0.5 * double(f[2])) / rho;
    }
  };
  // The last chunk is one of 8 or of 4 nodes, whichever overlaps less (a run of 11 computes
  // 12 nodes rather than 16).
  using Fixed = std::integral_constant<int, 8>;
  using Half = std::integral_constant<int, 4>;
  using General = std::integral_constant<int, 0>;
  const int n = b - a;
  if (n >= 8) {
    int c0 = a;
    for (; c0 + 8 <= b; c0 += 8) chunk(c0, Fixed{});
    if (b - c0 > 4) {
      chunk(b - 8, Fixed{});
    } else if (b > c0) {
      chunk(b - 4, Half{});
    }
  } else if (n >= 4) {
    chunk(a, Half{});
    if (n > 4) chunk(b - 4, Half{});
  } else {
    chunk(a, General{});
  }
}

template <class T>
void Lattice<T>::prefetch_line_velocity(int i, int j, int k0, int len) const {
#if defined(__GNUC__)
  const int a = std::max(k0, 1), b = std::min(k0 + len, nz_ - 1);
  if (a >= b) return;
  const std::size_t bytes = std::size_t(b - a) * sizeof(T);
  for (int q = 0; q < Q; ++q) {
    const T* src = odd_ ? f_.data() + opp(q) * stride_ +
                              spos(line_of(wrap_x(i - cx[q]), wrap_y(j - cy[q]))) - cz[q] + a
                        : f_.data() + q * stride_ + spos(line_of(i, j)) + a;
    const char* p = reinterpret_cast<const char*>(src);
    for (std::size_t o = 0; o < bytes + 63; o += 64) __builtin_prefetch(p + std::min(o, bytes - 1));
  }
  const char* pf = reinterpret_cast<const char*>(force_.data() + 3 * (line_index(i, j) + a));
  const std::size_t fbytes = 3 * bytes;
  for (std::size_t o = 0; o < fbytes + 63; o += 64) __builtin_prefetch(pf + std::min(o, fbytes - 1));
#else
  (void)i, (void)j, (void)k0, (void)len;
#endif
}

template <class T>
void Lattice<T>::macroscopic(double* rho, double* u) const {
  launch(n_, [=](index_t i) { node_macroscopic(i, rho[i], u + 3 * i); });
}

template <class T>
void Lattice<T>::get_populations(double* f) const {
  const std::int64_t n = n_;
  launch(n_, [=](index_t i) {
    for (int q = 0; q < Q; ++q) f[q * n + i] = double(incoming(i, q)) + w[q];
  });
}

template <class T>
void Lattice<T>::set_populations(const double* f) {
  T* dst = f_.data();
  const std::int64_t n = n_, sn = stride_;
  launch(n_, [=](index_t i) {
    const std::int64_t p = node_pos(i);
    for (int q = 0; q < Q; ++q) dst[q * sn + p] = T(f[q * n + i] - w[q]);
  });
  odd_ = false;
}

template <class T>
void Lattice<T>::NodeArrays::resize(std::size_t m) {
  // Two cache lines of slack at the end: the threads' scratch arrays are separate heap blocks,
  // and the last line one thread writes must not be the first line of another thread's block.
  const std::size_t slack = 128 / sizeof(T);
  for (auto* v : {&fx, &fy, &fz, &om_plus, &om_minus, &usq}) v->assign(m + slack, T(0));
  ghost.assign(m + 128 / sizeof(int), 0);
  phase.assign(m + 128, 0);
}

namespace {
// Per-node relaxation rates from the per-phase tables. Kept scalar on purpose: vectorised, this is
// a gather, which measured 2x slower for the whole step on this machine (gathers are microcoded
// under the Gather Data Sampling mitigation).
// Most runs lie in one phase: those are a vectorised test, and the kernel takes their two
// rates as scalars (lookup_rates).
template <class T>
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("no-tree-vectorize")))
#endif
void lookup_rates_scalar(const std::uint8_t* ph, const T* tp, const T* tm, T* op, T* om,
                         int nz) {
  for (int k = 0; k < nz; ++k) {
    op[k] = tp[ph[k]];
    om[k] = tm[ph[k]];
  }
}
// Returns whether the run lies in one phase: then only op[0] and om[0] are set, and the
// kernel takes the rates as scalars (the same values: the same bits), which spares the fill's
// two stores and the kernel's two loads a node (docs/performance.md, "A cheaper collision").
template <class T>
bool lookup_rates(const std::uint8_t* __restrict ph, const T* tp, const T* tm,
                  T* __restrict op, T* __restrict om, int nz) {
  const std::uint8_t p0 = ph[0];
  int mixed = 0;
#pragma omp simd reduction(| : mixed)
  for (int k = 0; k < nz; ++k) mixed |= ph[k] != p0;
  if (mixed) {
    lookup_rates_scalar(ph, tp, tm, op, om, nz);
    return false;
  }
  op[0] = tp[p0];
  om[0] = tm[p0];
  return true;
}

}  // namespace

template <class T>
void Lattice<T>::set_background_lines(const double* line_force, const double* scale_by_phase) {
  if (line_force == nullptr) {
    bg_line_.clear();
    return;
  }
  bg_line_.assign(line_force, line_force + 3 * std::int64_t(nx_) * ny_);
  std::copy(scale_by_phase, scale_by_phase + 256, bg_scale_);
}

namespace {
// The background force of one line's segment: most segments lie in one phase (a vectorised
// test and fill); the rest take each node's factor in a scalar loop (a vectorised table lookup
// is a gather, see lookup_rates_scalar).
template <class T>
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((optimize("no-tree-vectorize")))
#endif
void background_scalar(const std::uint8_t* ph, const double* scale, const double* line, T* fx,
                       T* fy, T* fz, int run) {
  for (int r = 0; r < run; ++r) {
    const double s = scale[ph[r]];
    fx[r] = T(s * line[0]);
    fy[r] = T(s * line[1]);
    fz[r] = T(s * line[2]);
  }
}
template <class T>
void background_run(const std::uint8_t* __restrict ph, const double* scale, const double* line,
                    T* __restrict fx, T* __restrict fy, T* __restrict fz, int run) {
  const std::uint8_t p0 = ph[0];
  int mixed = 0;
#pragma omp simd reduction(| : mixed)
  for (int r = 0; r < run; ++r) mixed |= ph[r] != p0;
  if (mixed) return background_scalar(ph, scale, line, fx, fy, fz, run);
  // The products of set_background_force (coupled solver): s * component in double, rounded.
  const T a = T(scale[p0] * line[0]), b = T(scale[p0] * line[1]), c = T(scale[p0] * line[2]);
#pragma omp simd
  for (int r = 0; r < run; ++r) {
    fx[r] = a;
    fy[r] = b;
    fz[r] = c;
  }
}
}  // namespace

template <class T>
template <bool Forced, bool Background>
void Lattice<T>::prepare_run(std::int64_t p0, int len, NodeArrays& a) const {
  static_assert(!(Forced && Background));
  // The run crosses z lines (and their ghosts) anywhere: split it into the lines' node segments.
  const std::int64_t rel = p0 - head_;
  std::int64_t line = rel / lz_;
  int k = static_cast<int>(rel % lz_) - 1;
  a.nghost = 0;
  int m = 0;
  std::int64_t next = 0;  // node index after the last node prepared
  std::uint8_t* ph = a.phase.data();
  const std::int64_t last_line = std::int64_t(nx_) * ny_ - 1;
  while (m < len) {
    if (k < 0) {
      // A ghost: no force, and the phase of the next line's first node (any valid rates would
      // do, as its result is discarded, but this keeps a run within one phase uniform).
      if constexpr (Forced || Background) a.fx[m] = a.fy[m] = a.fz[m] = T(0);
      ph[m] = phase_[std::min(line, last_line) * nz_];
      a.ghost[a.nghost++] = m;
      ++m;
      k = 0;
      continue;
    }
    const int run = std::min(nz_ - k, len - m);
    const std::int64_t base = line * nz_ + k;
    // Distinct arrays (scratch and force): restrict lets the AoS split vectorise (permutes).
    if constexpr (Forced) {
      const T* __restrict F = force_.data() + 3 * base;
      T* __restrict fx = a.fx.data() + m;
      T* __restrict fy = a.fy.data() + m;
      T* __restrict fz = a.fz.data() + m;
#pragma omp simd
      for (int r = 0; r < run; ++r) {
        fx[r] = F[3 * r];
        fy[r] = F[3 * r + 1];
        fz[r] = F[3 * r + 2];
      }
    }
    std::copy(phase_.data() + base, phase_.data() + base + run, ph + m);
    if constexpr (Background)
      background_run(ph + m, bg_scale_, bg_line_.data() + 3 * line, a.fx.data() + m,
                     a.fy.data() + m, a.fz.data() + m, run);
    m += run;
    k += run;
    next = base + run;
    if (k == nz_) {  // the ghost after a line's last node is the next line's first ghost
      k = -1;
      ++line;
    }
  }
  a.uniform = lookup_rates(ph, omega_plus_, omega_minus_, a.om_plus.data(), a.om_minus.data(), len);
  // On a lattice far beyond the caches these loops stalled on memory (a fifth of the step at
  // N = 128): the hardware prefetchers, busy with the 19 population streams, lose these two.
  // Fetch the next run's. On the examples' cache-sized lattices the prefetches only cost
  // (2-6 % of a step measured there), so they are left out below prefetch_inputs_'s size.
#if defined(__GNUC__)
  if (prefetch_inputs_ && next + len <= n_) {
    const char* nf = reinterpret_cast<const char*>(force_.data() + 3 * next);
    if (Forced)
      for (std::size_t b = 0; b < 3 * sizeof(T) * std::size_t(len); b += 64)
        __builtin_prefetch(nf + b);
    const char* np = reinterpret_cast<const char*>(phase_.data() + next);
    for (int b = 0; b < len; b += 64) __builtin_prefetch(np + b);
  }
#endif
}

template <class T>
template <Collision C, Swap S, bool Forced>
void Lattice<T>::collide_run(T* const* slot, std::int64_t p0, std::int64_t len,
                             Scratch& s) const {
  NodeArrays& a = s.chunk;
  for (std::int64_t c0 = 0; c0 < len; c0 += kChunk) {
    const int m = static_cast<int>(std::min<std::int64_t>(kChunk, len - c0));
    const bool background = !Forced && !bg_line_.empty();
    if (background)
      prepare_run<false, true>(p0 + c0, m, a);
    else
      prepare_run<Forced>(p0 + c0, m, a);
    T* sl[Q];
    for (int q = 0; q < Q; ++q) sl[q] = slot[q] + c0;
    if (a.uniform) {
      if (Forced || background)
        collide_range_uniform<C, S, T>(sl, 0, m, a.fx.data(), a.fy.data(), a.fz.data(),
                                       a.om_plus[0], a.om_minus[0], a.usq.data());
      else
        collide_range_uniform_unforced<C, S, T>(sl, 0, m, a.om_plus[0], a.om_minus[0],
                                                a.usq.data());
    } else if (Forced || background) {
      collide_range<C, S, T>(sl, 0, m, a.fx.data(), a.fy.data(), a.fz.data(), a.om_plus.data(),
                             a.om_minus.data(), a.usq.data());
    } else {
      collide_range_unforced<C, S, T>(sl, 0, m, a.om_plus.data(), a.om_minus.data(),
                                      a.usq.data());
    }
    for (int g = 0; g < a.nghost; ++g) a.usq[a.ghost[g]] = T(0);
    reduce_stability(a, 0, m, s);
  }
}

template <class T>
void Lattice<T>::reduce_stability(const NodeArrays& a, int k_begin, int k_end,
                                  Scratch& s) const {
  // |u|/c_s > 0.3 <=> |u|^2 > 0.03. A max and two integer counts: order-independent, so the
  // SIMD reduction gives the same result for any vector width.
  const T* usq = a.usq.data();
  const T limit = T(kMachLimit * kMachLimit / 3.0);
  T mx = 0;
  int nnan = 0, nfast = 0;
#pragma omp simd reduction(max : mx) reduction(+ : nnan, nfast)
  for (int k = k_begin; k < k_end; ++k) {
    const T v = usq[k];
    mx = v > mx ? v : mx;  // NaN compares false: ignored here, counted below
    nnan += (v != v) ? 1 : 0;
    nfast += (v > limit) ? 1 : 0;
  }
  if (double(mx) > s.max_usq) s.max_usq = double(mx);
  s.n_nan += nnan;
  s.n_fast += nfast;
}

// Ghost slots of x plane i that the streaming step reads: at k = -1 the directions s with
// cz_s = -1 (node k = 0 of line l - c_s reads slot s at its x + c_s), at k = nz those with
// cz_s = +1. Periodic in z: the line's own slot s at the other end. Wall: node x = g - c_s
// bounces back, receiving population opp(s) from its own slot opp(s) with the moving-wall term.
// Fill: those values into the ghosts, before the plane's sweep. Otherwise the inverse, after it:
// what the end nodes wrote into the ghosts goes where the next local step reads it (the wall
// term added again, since the outgoing population leaves with it removed:
// -2 w_s (c_s . u_w) / c_s^2 = +corr[opp(s)]).
template <class T>
template <bool Fill>
void Lattice<T>::exchange_ghosts(int i) {
  T* f = f_.data();
  const std::int64_t n = stride_, p0 = spos(line_of(i, 0));
  const int ny = ny_, nz = nz_;
#pragma GCC unroll 19
  for (int q = 1; q < Q; ++q) {
    if (cz[q] == 0) continue;
    T* g = f + q * n + p0 + (cz[q] < 0 ? -1 : nz);
    if (!walls_) {
      T* x = f + q * n + p0 + (cz[q] < 0 ? nz - 1 : 0);
      for (int j = 0; j < ny; ++j) {
        if constexpr (Fill) {
          g[j * lz_] = x[j * lz_];
        } else {
          x[j * lz_] = g[j * lz_];
        }
      }
    } else {
      const T c = cz[q] < 0 ? corr_lo_[opp(q)] : corr_hi_[opp(q)];
      const int is = wrap_x(i - cx[q]), off = cz[q] < 0 ? 0 : nz - 1;
      T* x = f + opp(q) * n + off;
      for (int j = 0; j < ny; ++j) {
        const std::int64_t p = spos(line_of(is, wrap_y(j - cy[q])));
        if constexpr (Fill) {
          g[j * lz_] = x[p] + c;
        } else {
          x[p] = g[j * lz_] + c;
        }
      }
    }
  }
}

template <class T>
template <Collision C>
void Lattice<T>::step_even(std::vector<Scratch>& scratch) {
  // Local step: population q of node x is read from slot q and written to slot opp(q). No node
  // touches another's slots, so the whole lattice is one run of positions (ghosts included),
  // cut into chunks regardless of the z lines (on short lines, per-line runs spent much of their
  // time in the vector loop's remainder: nz = 25 is 3 vectors of 8 and one node).
  T* f = f_.data();
  const std::int64_t n = stride_, np = std::int64_t(nx_) * ny_ * lz_;
  const std::int64_t nchunks = (np + kChunk - 1) / kChunk;
  const std::int64_t plane = std::int64_t(ny_) * lz_;
#pragma omp parallel if (parallel_step())
  {
    Scratch& s = scratch[static_cast<std::size_t>(omp_get_thread_num())];
#pragma omp for schedule(static)
    for (std::int64_t c = 0; c < nchunks; ++c) {
      const std::int64_t p0 = head_ + c * kChunk;
      T* slot[Q];
      for (int q = 0; q < Q; ++q) slot[q] = f + q * n + p0;
      const std::int64_t len = std::min<std::int64_t>(kChunk, head_ + np - p0);
      // the chunk's planes: its first and last position's (a chunk is shorter than a plane)
      if (plane_forced((p0 - head_) / plane) || plane_forced((p0 - head_ + len - 1) / plane))
        collide_run<C, Swap::Local, true>(slot, p0, len, s);
      else
        collide_run<C, Swap::Local, false>(slot, p0, len, s);
    }
  }
}

template <class T>
template <Collision C>
void Lattice<T>::step_odd(std::vector<Scratch>& scratch) {
  const int nx = nx_;
  // The sweep of x plane i reads and writes the ghosts of planes i - 1, i and i + 1 (periodic in
  // x): the ghosts of a plane are filled before the plane before it is swept, and returned once
  // the plane after it is, so that both passes find the plane's lines still in cache (as a
  // separate pass over the lattice they cost a fifth of the step). A thread's first and last
  // planes are neighbours of other threads' planes: those are filled before a barrier and
  // returned after one.
  auto fill_plane = [&](int i) { exchange_ghosts<true>(i); };
  auto return_plane = [&](int i) { exchange_ghosts<false>(i); };
  auto sweep_plane = [&](int i, Scratch& s) {
    if (plane_forced(i))
      sweep_plane_odd<C, 1>(i, s);
    else
      sweep_plane_odd<C, 0>(i, s);
  };
#pragma omp parallel if (parallel_step())
  {
    Scratch& s = scratch[static_cast<std::size_t>(omp_get_thread_num())];
    const int nt = omp_get_num_threads(), t = omp_get_thread_num();
    const int first = int(std::int64_t(nx) * t / nt), last = int(std::int64_t(nx) * (t + 1) / nt) - 1;
    if (first <= last) {
      fill_plane(first);
      if (last != first) fill_plane(last);
    }
#pragma omp barrier
    for (int i = first; i <= last; ++i) {
      if (i + 1 < last) fill_plane(i + 1);
      sweep_plane(i, s);
      if (i - 1 > first) return_plane(i - 1);
    }
#pragma omp barrier
    if (first <= last) {
      return_plane(first);
      if (last != first) return_plane(last);
    }
  }
}

// One x plane of the streaming step, with the force read (Mode 1) or taken as +0 (Mode 0).
template <class T>
template <Collision C, int Mode>
void Lattice<T>::sweep_plane_odd(int i, Scratch& s) {
  constexpr bool kForced = Mode == 1;
  T* f = f_.data();
  const std::int64_t n = stride_;
  const int ny = ny_;
  T* slot[Q];
  // Population q arriving at x left x - c_q, where it sits in slot opp(q); after collision it
  // goes to slot q of x + c_q. Population opp(q) arrives from the same place (slot q of
  // x + c_q): one pointer per slot, slot[q] at x + c_q for the run's first position.
  // The lines at the y edges (their y neighbours wrap): their nodes alone, no ghosts.
  for (int j : {0, ny - 1}) {
    for (int q = 0; q < Q; ++q)
      slot[q] = f + q * n + spos(line_of(wrap_x(i + cx[q]), wrap_y(j + cy[q]))) + cz[q];
    collide_run<C, Swap::Stream, kForced>(slot, spos(line_of(i, j)), nz_, s);
    if (ny == 1) break;
  }
  // Lines 1 .. ny - 2: one pointer offset for every position, ghosts included, from the first
  // line's k = -1 to the last one's k = nz - 1 (its k = nz ghost is line ny - 1's k = -1, which
  // the edge line's own pointers reach).
  if (ny > 2) {
    for (int q = 0; q < Q; ++q)
      slot[q] = f + q * n + spos(line_of(wrap_x(i + cx[q]), 1 + cy[q])) - 1 + cz[q];
    collide_run<C, Swap::Stream, kForced>(slot, spos(line_of(i, 1)) - 1, (ny - 2) * lz_, s);
  }
}

// The planes s0 .. s0 + len - 1 (periodic) of the local step: positions in chunks as in
// step_even (within a plane the chunks' boundaries do not change what a node computes).
template <class T>
template <Collision C, int Mode>
void Lattice<T>::sweep_planes_even(int s0, int len, Scratch& s) {
  T* f = f_.data();
  const std::int64_t n = stride_, plane = std::int64_t(ny_) * lz_;
  // A segment that wraps is two runs of positions.
  const int first_len = std::min(len, nx_ - s0);
  const int runs[2][2] = {{s0, first_len}, {0, len - first_len}};
  for (const auto& r : runs) {
    if (r[1] <= 0) continue;
    const std::int64_t begin = head_ + r[0] * plane, end = begin + r[1] * plane;
    for (std::int64_t p0 = begin; p0 < end; p0 += kChunk) {
      T* slot[Q];
      for (int q = 0; q < Q; ++q) slot[q] = f + q * n + p0;
      const std::int64_t len_c = std::min<std::int64_t>(kChunk, end - p0);
      bool forced = Mode == 1;
      if constexpr (Mode == 2)
        forced = plane_forced((p0 - head_) / plane) || plane_forced((p0 - head_ + len_c - 1) / plane);
      if (forced)
        collide_run<C, Swap::Local, true>(slot, p0, len_c, s);
      else
        collide_run<C, Swap::Local, false>(slot, p0, len_c, s);
    }
  }
}

// A segment of the split step. Odd parity: the ghosts of its end planes were filled in
// split_setup and are returned in split_end (their neighbours lie in other segments, which
// other threads sweep meanwhile); those of its inner planes are filled just ahead of the sweep
// and returned just behind it, as in step_odd, while the lines are in cache.
template <class T>
template <Collision C>
void Lattice<T>::sweep_segment(int s0, int len, int forced_mode, Scratch& s) {
  if (!odd_) {
    if (forced_mode == 0) sweep_planes_even<C, 0>(s0, len, s);
    else if (forced_mode == 1) sweep_planes_even<C, 1>(s0, len, s);
    else sweep_planes_even<C, 2>(s0, len, s);
    return;
  }
  auto plane = [&](int r) { return wrap_x(s0 + r); };
  auto sweep = [&](int i) {
    if (forced_mode == 1 || (forced_mode == 2 && plane_forced(i)))
      sweep_plane_odd<C, 1>(i, s);
    else
      sweep_plane_odd<C, 0>(i, s);
  };
  if (len >= 3) exchange_ghosts<true>(plane(1));
  for (int r = 0; r < len; ++r) {
    if (r >= 1 && r + 1 <= len - 2) exchange_ghosts<true>(plane(r + 1));
    sweep(plane(r));
    if (r - 1 >= 1 && r - 1 <= len - 2) exchange_ghosts<false>(plane(r - 1));
  }
}

template <class T>
void Lattice<T>::reset_stability() {
  for (auto& s : scratch_) {
    s.max_usq = 0.0;
    s.n_nan = 0;
    s.n_fast = 0;
  }
}

// After a step: the parity flips and the threads' stability counters are summed (a max and two
// counts: the same for any partition of the nodes).
template <class T>
StepStatus Lattice<T>::finish_step() {
  odd_ = !odd_;
  ++time_step_;
  std::int64_t n_nan = 0, n_fast = 0;
  double max_usq = 0.0;
  for (const auto& s : scratch_) {
    n_nan += s.n_nan;
    n_fast += s.n_fast;
    if (s.max_usq > max_usq) max_usq = s.max_usq;
  }
  const double mach = std::sqrt(3.0 * max_usq);
  if (n_nan > 0) return {1, 1, mach};
  if (n_fast > 0) return {1, 2, mach};
  return {1, 0, mach};
}

template <class T>
void Lattice<T>::split_setup(int hold_first, int hold_count, bool free_forced) {
  const std::size_t nthreads = static_cast<std::size_t>(omp_get_max_threads());
  if (scratch_.size() < nthreads) {
    scratch_.resize(nthreads);
    for (auto& sc : scratch_) sc.chunk.resize(kChunk);
  }
  reset_stability();
  split_free_forced_ = free_forced;
  const int team = std::max(1, omp_get_num_threads());
  hold_count = std::max(0, std::min(hold_count, nx_));
  const int h0 = ((hold_first % nx_) + nx_) % nx_;
  seg_first_.clear();
  seg_len_.clear();
  // Each arc in up to two segments per thread, of at least two planes: enough pieces for the
  // threads to share the free arc while one of them is busy with the membrane, few enough that
  // the end planes' ghost passes (outside the cache-friendly order) stay a small part.
  auto cut = [&](int first, int count) {
    if (count <= 0) return;
    const int pieces = std::max(1, std::min(2 * team, count / 2));
    for (int p = 0; p < pieces; ++p) {
      const int a = int(std::int64_t(count) * p / pieces), b = int(std::int64_t(count) * (p + 1) / pieces);
      seg_first_.push_back((first + a) % nx_);
      seg_len_.push_back(b - a);
    }
  };
  cut((h0 + hold_count) % nx_, nx_ - hold_count);
  seg_free_ = static_cast<int>(seg_first_.size());
  cut(h0, hold_count);
  seg_edges_.clear();
  for (std::size_t g = 0; g < seg_first_.size(); ++g) {
    seg_edges_.push_back(seg_first_[g]);
    if (seg_len_[g] > 1) seg_edges_.push_back((seg_first_[g] + seg_len_[g] - 1) % nx_);
  }
  split_odd_ = odd_;
  if (odd_)
    for (int i : seg_edges_) exchange_ghosts<true>(i);
  split_next_.store(0, std::memory_order_relaxed);
  split_ready_.store(true, std::memory_order_release);
}

namespace {
// Waits for another thread of the team to set flag: a short spin (the wait is usually a few
// microseconds), then yielding the core, so that with more threads than cores the thread
// being waited for gets to run.
void wait_for(const std::atomic<bool>& flag) {
  for (int spin = 0; !flag.load(std::memory_order_acquire); ++spin)
    if (spin > 2000) std::this_thread::yield();
}
}  // namespace

template <class T>
void Lattice<T>::split_work() {
  wait_for(split_ready_);
  Scratch& s = scratch_[static_cast<std::size_t>(omp_get_thread_num())];
  const int nseg = static_cast<int>(seg_first_.size());
  for (;;) {
    const int g = split_next_.fetch_add(1, std::memory_order_relaxed);
    if (g >= nseg) break;
    if (g >= seg_free_)
      wait_for(split_held_);
    const int mode = g < seg_free_ ? (split_free_forced_ ? 1 : 0) : 2;
    if (collision_ == Collision::BGK)
      sweep_segment<Collision::BGK>(seg_first_[g], seg_len_[g], mode, s);
    else
      sweep_segment<Collision::TRT>(seg_first_[g], seg_len_[g], mode, s);
  }
}

template <class T>
StepStatus Lattice<T>::split_end() {
  // Every segment is swept (the caller's barrier): the end planes' ghosts go back.
  // (The parity as split_setup saw it: the single below flips odd_ while other threads may
  // not have reached this loop yet, and every thread must meet the same worksharing loops.)
  const std::int64_t ne = split_odd_ ? static_cast<std::int64_t>(seg_edges_.size()) : 0;
#pragma omp for schedule(static)
  for (std::int64_t e = 0; e < ne; ++e) exchange_ghosts<false>(seg_edges_[static_cast<std::size_t>(e)]);
#pragma omp single
  {
    split_status_ = finish_step();
    split_ready_.store(false, std::memory_order_relaxed);
    split_held_.store(false, std::memory_order_relaxed);
  }
  return split_status_;
}

template <class T>
StepStatus Lattice<T>::run_split(int hold_first, int hold_count, bool free_forced) {
  StepStatus st{};
#pragma omp parallel if (parallel_step())
  {
    if (omp_get_thread_num() == 0) split_setup(hold_first, hold_count, free_forced);
    if (omp_get_thread_num() == omp_get_num_threads() - 1) split_release_held();
    split_work();
#pragma omp barrier
    const StepStatus r = split_end();
#pragma omp master
    st = r;
  }
  return st;
}

template <class T>
StepStatus Lattice<T>::run(std::int64_t nsteps) {
  const std::size_t nthreads = static_cast<std::size_t>(omp_get_max_threads());
  if (scratch_.size() < nthreads) {
    scratch_.resize(nthreads);
    for (auto& s : scratch_) s.chunk.resize(kChunk);
  }
  double max_usq = 0.0;
  for (std::int64_t step = 0; step < nsteps; ++step) {
    for (auto& s : scratch_) {
      s.max_usq = 0.0;
      s.n_nan = 0;
      s.n_fast = 0;
    }
    if (collision_ == Collision::BGK) {
      odd_ ? step_odd<Collision::BGK>(scratch_) : step_even<Collision::BGK>(scratch_);
    } else {
      odd_ ? step_odd<Collision::TRT>(scratch_) : step_even<Collision::TRT>(scratch_);
    }
    odd_ = !odd_;
    ++time_step_;
    std::int64_t n_nan = 0, n_fast = 0;
    for (const auto& s : scratch_) {
      n_nan += s.n_nan;
      n_fast += s.n_fast;
      if (s.max_usq > max_usq) max_usq = s.max_usq;
    }
    if (n_nan > 0) return {step + 1, 1, std::sqrt(3.0 * max_usq)};
    if (n_fast > 0) return {step + 1, 2, std::sqrt(3.0 * max_usq)};
  }
  return {nsteps, 0, std::sqrt(3.0 * max_usq)};
}

template <class T>
void Lattice<T>::get_storage(double* s, bool& odd) const {
  const T* src = f_.data();
  const std::int64_t n = stride_, sn = storage_stride_, nn = n_;
  launch(sn, [=](index_t i) {
    const std::int64_t p = i < nn ? node_pos(i) : 0;
    for (int q = 0; q < Q; ++q) s[q * sn + i] = i < nn ? double(src[q * n + p]) : 0.0;
  });
  odd = odd_;
}

template <class T>
void Lattice<T>::set_storage(const double* s, bool odd) {
  T* dst = f_.data();
  const std::int64_t n = stride_, sn = storage_stride_;
  launch(n_, [=](index_t i) {
    const std::int64_t p = node_pos(i);
    for (int q = 0; q < Q; ++q) dst[q * n + p] = T(s[q * sn + i]);
  });
  odd_ = odd;
}

template class Lattice<float>;
template class Lattice<double>;

}  // namespace rbcflow::lattice
