#include "lattice/lattice.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <type_traits>

#include "lattice/launch_lines.hpp"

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

// The SIMD launcher of the node body over nodes [k_begin, k_end) of a line, with 512-bit
// vectors where available. Each node's slots are its own (AA pattern): no dependence between
// lanes. (The stability reduction stays in a separate loop: fused here, its three extra live
// vectors made the kernel spill, 2x slower.)
template <Collision C, Swap S, class T>
RBCFLOW_WIDE_SIMD void collide_range(T* const* slot, std::ptrdiff_t k_begin, std::ptrdiff_t k_end,
                                     const T* fx, const T* fy, const T* fz, const T* op,
                                     const T* om, T* usq) {
#pragma omp simd
  for (std::ptrdiff_t k = k_begin; k < k_end; ++k)
    usq[k] = collide_node<C, S, T>(slot, k, fx[k], fy[k], fz[k], op[k], om[k]);
}
}  // namespace

template <class T>
Lattice<T>::Lattice(int nx, int ny, int nz, Collision c, double magic)
    : nx_(nx),
      ny_(ny),
      nz_(nz),
      n_(std::int64_t(nx) * ny * nz),
      stride_(padded_stride_t<T>(n_)),
      collision_(c),
      magic_(magic) {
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
}

template <class T>
void Lattice<T>::init_equilibrium(double rho, const double u[3]) {
  for (int q = 0; q < Q; ++q) {
    const T h = T(shifted_equilibrium(q, rho, u[0], u[1], u[2]));
    T* fq = f_.data() + q * stride_;
    launch(n_, [=](index_t i) { fq[i] = h; });
  }
  odd_ = false;
  time_step_ = 0;
}

template <class T>
void Lattice<T>::init_equilibrium_fields(const double* rho, const double* u) {
  T* f = f_.data();
  const std::int64_t n = stride_;
  launch(n_, [=](index_t i) {
    for (int q = 0; q < Q; ++q)
      f[q * n + i] = T(shifted_equilibrium(q, rho[i], u[3 * i], u[3 * i + 1], u[3 * i + 2]));
  });
  odd_ = false;
  time_step_ = 0;
}

template <class T>
T Lattice<T>::incoming(std::int64_t idx, int q) const {
  if (!odd_) return f_[q * stride_ + idx];
  const int k = static_cast<int>(idx % nz_);
  const std::int64_t ij = idx / nz_;
  const int j = static_cast<int>(ij % ny_);
  const int i = static_cast<int>(ij / ny_);
  if (walls_ && cz[q] == 1 && k == 0) {
    double cu = cx[q] * u_lo_[0] + cy[q] * u_lo_[1] + cz[q] * u_lo_[2];
    return f_[q * stride_ + idx] + T(6.0 * w[q] * cu);
  }
  if (walls_ && cz[q] == -1 && k == nz_ - 1) {
    double cu = cx[q] * u_hi_[0] + cy[q] * u_hi_[1] + cz[q] * u_hi_[2];
    return f_[q * stride_ + idx] + T(6.0 * w[q] * cu);
  }
  int kk = k - cz[q];
  kk = kk < 0 ? kk + nz_ : (kk >= nz_ ? kk - nz_ : kk);
  const std::int64_t src = line_index(wrap_x(i - cx[q]), wrap_y(j - cy[q])) + kk;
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
  if (!odd_) {
    for (int q = 0; q < Q; ++q) add(q, f_[q * stride_ + idx]);
  } else {
    // The IBM interpolation calls this for every support node every step: decompose the index
    // and find the neighbour lines once, not once per direction as incoming() does.
    const int k = static_cast<int>(idx % nz_);
    const std::int64_t ij = idx / nz_;
    const int j = static_cast<int>(ij % ny_);
    const int i = static_cast<int>(ij / ny_);
    const int km = k == 0 ? nz_ - 1 : k - 1, kp = k == nz_ - 1 ? 0 : k + 1;
    for (int q = 0; q < Q; ++q) {
      if (walls_ && cz[q] == 1 && k == 0) {
        const double cu = cx[q] * u_lo_[0] + cy[q] * u_lo_[1] + cz[q] * u_lo_[2];
        add(q, f_[q * stride_ + idx] + T(6.0 * w[q] * cu));
        continue;
      }
      if (walls_ && cz[q] == -1 && k == nz_ - 1) {
        const double cu = cx[q] * u_hi_[0] + cy[q] * u_hi_[1] + cz[q] * u_hi_[2];
        add(q, f_[q * stride_ + idx] + T(6.0 * w[q] * cu));
        continue;
      }
      const int kk = cz[q] == 0 ? k : (cz[q] > 0 ? km : kp);
      const std::int64_t src = line_index(wrap_x(i - cx[q]), wrap_y(j - cy[q])) + kk;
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
  // Odd parity reads node x - c_q: the line's end nodes (k = 0, nz - 1) wrap or meet a wall, so
  // they take the general path; so do both parities' nodes when the line is too short to bother.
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
    src[q] = odd_ ? f_.data() + opp(q) * stride_ + line_index(wrap_x(i - cx[q]), wrap_y(j - cy[q])) -
                        cz[q]
                  : f_.data() + q * stride_ + line_index(i, j);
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
                              line_index(wrap_x(i - cx[q]), wrap_y(j - cy[q])) - cz[q] + a
                        : f_.data() + q * stride_ + line_index(i, j) + a;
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
    for (int q = 0; q < Q; ++q) dst[q * sn + i] = T(f[q * n + i] - w[q]);
  });
  odd_ = false;
}

template <class T>
void Lattice<T>::NodeArrays::resize(std::size_t m) {
  // Two cache lines of slack at the end: the threads' scratch arrays are separate heap blocks,
  // and the last line one thread writes must not be the first line of another thread's block.
  const std::size_t slack = 128 / sizeof(T);
  for (auto* v : {&fx, &fy, &fz, &om_plus, &om_minus, &usq}) v->assign(m + slack, T(0));
}

namespace {
// Per-node relaxation rates from the per-phase tables. Kept scalar on purpose: vectorised, this is
// a gather, which measured 2x slower for the whole step on this machine (gathers are microcoded
// under the Gather Data Sampling mitigation).
// Most lines lie in one phase: those are a vectorised test and fill.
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
template <class T>
void lookup_rates(const std::uint8_t* __restrict ph, const T* tp, const T* tm,
                  T* __restrict op, T* __restrict om, int nz) {
  const std::uint8_t p0 = ph[0];
  int mixed = 0;
#pragma omp simd reduction(| : mixed)
  for (int k = 0; k < nz; ++k) mixed |= ph[k] != p0;
  if (mixed) return lookup_rates_scalar(ph, tp, tm, op, om, nz);
  const T a = tp[p0], b = tm[p0];
#pragma omp simd
  for (int k = 0; k < nz; ++k) {
    op[k] = a;
    om[k] = b;
  }
}
}  // namespace

template <class T>
void Lattice<T>::prepare_line(std::int64_t base, int nz, NodeArrays& a) const {
  // Distinct arrays (scratch and force): restrict lets the AoS split vectorise (permutes).
  const T* __restrict F = force_.data() + 3 * base;
  T* __restrict fx = a.fx.data();
  T* __restrict fy = a.fy.data();
  T* __restrict fz = a.fz.data();
#pragma omp simd
  for (int k = 0; k < nz; ++k) {
    fx[k] = F[3 * k];
    fy[k] = F[3 * k + 1];
    fz[k] = F[3 * k + 2];
  }
  lookup_rates(phase_.data() + base, omega_plus_, omega_minus_, a.om_plus.data(),
               a.om_minus.data(), nz);
  // These two loops stalled on memory (a fifth of the step at N = 128): the hardware
  // prefetchers, busy with the 19 population streams, lose these two. Fetch the next run's.
#if defined(__GNUC__)
  if (base + 2 * std::int64_t(nz) <= n_) {
    const char* nf = reinterpret_cast<const char*>(F + 3 * nz);
    for (std::size_t b = 0; b < 3 * sizeof(T) * std::size_t(nz); b += 64)
      __builtin_prefetch(nf + b);
    const char* np = reinterpret_cast<const char*>(phase_.data() + base + nz);
    for (int b = 0; b < nz; b += 64) __builtin_prefetch(np + b);
  }
#endif
}

template <class T>
template <Collision C, Swap S>
void Lattice<T>::collide_line(T* const* slot, int k_begin, int k_end, NodeArrays& a,
                              Scratch& s) const {
  collide_range<C, S, T>(slot, k_begin, k_end, a.fx.data(), a.fy.data(), a.fz.data(),
                         a.om_plus.data(), a.om_minus.data(), a.usq.data());
  reduce_stability(a, k_begin, k_end, s);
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

template <class T>
template <Collision C>
void Lattice<T>::step_even(std::vector<Scratch>& scratch) {
  // Local step: population q of node x is read from slot q and written to slot opp(q). No node
  // touches another's slots, so the whole lattice is one run, cut into chunks of kChunk nodes
  // regardless of the z lines (on short lines, per-line runs spent much of their time in the
  // vector loop's remainder: nz = 25 is 3 vectors of 8 and one node).
  T* f = f_.data();
  const std::int64_t n = stride_, nn = n_;
  const std::int64_t nchunks = (nn + kChunk - 1) / kChunk;
  launch_with_scratch(nchunks, scratch, [&, f, n, nn](index_t c, Scratch& s) {
    const std::int64_t base = c * kChunk;
    const int len = static_cast<int>(std::min<std::int64_t>(kChunk, nn - base));
    prepare_line(base, len, s.chunk);
    T* slot[Q];
    for (int q = 0; q < Q; ++q) slot[q] = f + q * n + base;
    collide_line<C, Swap::Local>(slot, 0, len, s.chunk, s);
  }, parallel_step());
}

template <class T>
template <Collision C>
void Lattice<T>::step_odd(std::vector<Scratch>& scratch) {
  T* f = f_.data();
  const std::int64_t n = stride_;
  const int nz = nz_;
  // Moving-wall terms 2 w_q rho_w (c_q . u_w) / c_s^2 with the reference density rho_w = 1.
  T corr_lo[Q], corr_hi[Q];
  for (int q = 0; q < Q; ++q) {
    corr_lo[q] = T(6.0 * w[q] * (cx[q] * u_lo_[0] + cy[q] * u_lo_[1] + cz[q] * u_lo_[2]));
    corr_hi[q] = T(6.0 * w[q] * (cx[q] * u_hi_[0] + cy[q] * u_hi_[1] + cz[q] * u_hi_[2]));
  }
  // The split of every line, and where each end node's slots are, depend on nz and the walls
  // only: once per step, not once per line.
  // Interior nodes 1 .. nvec, whole vectors only: the z neighbours are within the line.
  const int nvec = nz >= 3 ? (nz - 2) / kVec * kVec : 0;
  const int k0 = 1 + nvec;
  const int nleft = nz >= 3 ? nz - 1 - k0 : 0;
  const int ends[2] = {0, nz - 1};
  const int nends = nz == 1 ? 1 : 2;
  const int nbuf = nleft + nends;
  // End node e, slot s: in the neighbour line, at dst[s] + end_off (periodic wrap in z
  // included), or with a wall the node's own slot opp(s), at f + base + end_off.
  std::int64_t end_off[2][Q];
  bool end_own[2][Q];
  T end_corr[2][Q];
  for (int e = 0; e < nends; ++e) {
    const int k = ends[e];
    for (int q = 0; q < Q; ++q) {
      const int kk = k + cz[q];
      end_corr[e][q] = T(0);
      end_own[e][q] = false;
      if (kk >= 0 && kk < nz) {
        end_off[e][q] = kk;
      } else if (!walls_) {
        end_off[e][q] = kk < 0 ? kk + nz : kk - nz;
      } else {
        end_own[e][q] = true;
        end_off[e][q] = opp(q) * n + k;
        end_corr[e][q] = kk < 0 ? corr_lo[opp(q)] : corr_hi[opp(q)];
      }
    }
  }
  // The buffered nodes of several lines are collided together: at nz = 25 a line leaves 9
  // nodes for the buffer, which alone would take a run of 16 lanes (fp64) for 9 nodes. Every
  // node's slots are touched by that node only, so deferring a line's buffered nodes past the
  // next lines' vector runs changes nothing; each node's update is the same, so are the bits.
  const std::int64_t nl = std::int64_t(nx_) * ny_;
  const int ny = ny_;
  auto flush = [&](Scratch& s) {
    const int fill = s.rest_lines.empty() ? 0
                                           : s.rest_lines.back().first + nbuf;
    if (fill == 0) return;
    // Lanes past fill hold stale (finite) values of earlier lines: collided, never written
    // back, and left out of the stability check.
    const int npad = (fill + kVec - 1) / kVec * kVec;
    T* hb = s.rest_h.data();
    NodeArrays& a = s.rest;
    T* hslot[Q];
    for (int q = 0; q < Q; ++q) hslot[q] = hb + q * kRest;
    // Local kind on the buffer: population q read from row q, the post-collision one written
    // to row opp(q), the row that holds what slot q gave; it goes back to slot q.
    collide_range<C, Swap::Local, T>(hslot, 0, npad, a.fx.data(), a.fy.data(), a.fz.data(),
                                     a.om_plus.data(), a.om_minus.data(), a.usq.data());
    reduce_stability(a, 0, fill, s);
    for (const BufferedLine& bl : s.rest_lines) {
      for (int q = 0; q < Q; ++q) {
        const T* row = hb + opp(q) * kRest + bl.first;
        T* to = bl.slot[q] + k0;
        for (int m = 0; m < nleft; ++m) to[m] = row[m];
        for (int e = 0; e < nends; ++e) *bl.end_addr[e][q] = row[nleft + e] + end_corr[e][q];
      }
    }
    s.rest_lines.clear();
  };
  auto line_body = [&, f, n, nz, ny](std::int64_t l, Scratch& s) {
    const int i = static_cast<int>(l / ny);
    const int j = static_cast<int>(l % ny);
    const std::int64_t base = l * nz;
    prepare_line(base, nz, s.line);
    // Population q arriving at x left x - c_q, where it sits in slot opp(q); after collision it
    // goes to slot q of x + c_q. dst[q]: slot q of the neighbour line (i + cx_q, j + cy_q).
    T* dst[Q];
    for (int q = 0; q < Q; ++q)
      dst[q] = f + q * n + line_index(wrap_x(i + cx[q]), wrap_y(j + cy[q]));
    // Population q is written to slot q of x + c_q; population opp(q) arrives from the same
    // place (x - c_opp(q) = x + c_q, slot opp(opp(q)) = q): one pointer per slot.
    BufferedLine bl;
    T* const* slot = bl.slot;
    for (int q = 0; q < Q; ++q) bl.slot[q] = dst[q] + cz[q];
    if (nvec > 0) collide_line<C, Swap::Stream>(slot, 1, 1 + nvec, s.line, s);
    // The rest of the line through the buffer (left to the vector loop's remainder, narrower
    // vectors and scalar, and the end nodes one by one, these up to kVec + 1 nodes cost as
    // much as 60 others at nz = 128): the interior nodes k0 .. nz - 2 left over, then the end
    // nodes k = 0 and nz - 1 (or the single node of nz = 1), where the z neighbour wraps
    // around (periodic) or is a wall. Slot s carries population opp(s), which arrives from
    // x + c_s, and receives population s, which leaves towards x + c_s. With a wall there,
    // half-way bounce-back: both are the node's own slot opp(s) (where the local step left
    // population opp(s) reversed), the incoming value with the moving-wall term added and the
    // outgoing one with it removed, -2 w_s (c_s . u_w) / c_s^2 = +corr[opp(s)].
    for (int e = 0; e < nends; ++e)
      for (int q = 0; q < Q; ++q)
        bl.end_addr[e][q] = (end_own[e][q] ? f + base : dst[q]) + end_off[e][q];
    if (!s.rest_lines.empty() && s.rest_lines.back().first + 2 * nbuf > kRest) flush(s);
    bl.first = s.rest_lines.empty() ? 0 : s.rest_lines.back().first + nbuf;
    T* hb = s.rest_h.data() + bl.first;
    for (int q = 0; q < Q; ++q) {
      T* row = hb + opp(q) * kRest;  // slot q gives population opp(q)
      const T* from = slot[q] + k0;
      for (int m = 0; m < nleft; ++m) row[m] = from[m];
      for (int e = 0; e < nends; ++e) row[nleft + e] = *bl.end_addr[e][q] + end_corr[e][q];
    }
    NodeArrays& a = s.rest;
    for (int m = 0; m < nbuf; ++m) {
      const int k = m < nleft ? k0 + m : ends[m - nleft];
      a.fx[bl.first + m] = s.line.fx[k];
      a.fy[bl.first + m] = s.line.fy[k];
      a.fz[bl.first + m] = s.line.fz[k];
      a.om_plus[bl.first + m] = s.line.om_plus[k];
      a.om_minus[bl.first + m] = s.line.om_minus[k];
    }
    s.rest_lines.push_back(bl);
  };
  // Each thread its contiguous range of lines (static schedule), then its last buffer.
#pragma omp parallel if (parallel_step())
  {
    Scratch& s = scratch[static_cast<std::size_t>(omp_get_thread_num())];
    s.rest_lines.clear();
#pragma omp for schedule(static) nowait
    for (std::int64_t l = 0; l < nl; ++l) line_body(l, s);
    flush(s);
  }
}

template <class T>
StepStatus Lattice<T>::run(std::int64_t nsteps) {
  const std::size_t nthreads = static_cast<std::size_t>(omp_get_max_threads());
  if (scratch_.size() < nthreads) {
    scratch_.resize(nthreads);
    for (auto& s : scratch_) {
      s.line.resize(static_cast<std::size_t>(nz_));
      s.rest.resize(kRest);
      s.chunk.resize(kChunk);
      s.rest_h.assign(std::size_t(Q) * kRest + 128 / sizeof(T), T(0));  // slack as above
      s.rest_lines.reserve(kRest);
    }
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
  launch(storage_size(), [=](index_t i) { s[i] = double(src[i]); });
  odd = odd_;
}

template <class T>
void Lattice<T>::set_storage(const double* s, bool odd) {
  T* dst = f_.data();
  launch(storage_size(), [=](index_t i) { dst[i] = T(s[i]); });
  odd_ = odd;
}

template class Lattice<float>;
template class Lattice<double>;

}  // namespace rbcflow::lattice
