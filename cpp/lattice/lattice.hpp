// D3Q19 lattice Boltzmann core: BGK/TRT collision, Guo forcing, per-node relaxation time through a
// phase field, periodic boundaries and half-way bounce-back walls at z = -1/2 and z = nz - 1/2.
//
// Storage: one population array, structure of arrays (direction-major: f[q * stride + idx], the
// stride padded against 4K aliasing), shifted
// populations h = f - w_q, streamed in place with the AA pattern (Bailey et al. 2009):
//   even parity: every node reads its own 19 slots, collides, writes population q into slot opp(q)
//                of the same node (so the step runs over the lattice in chunks, ignoring lines);
//   odd parity:  every node reads population q from slot opp(q) of node x - c_q, collides, writes it
//                into slot q of node x + c_q.
// After an odd-parity step the layout is canonical again (slot q at x holds f_q(x)). Each node reads
// and writes the same set of memory locations, so no second array and no write-allocate traffic.
#pragma once

#include <cstdint>
#include <vector>

#include "lattice/collide.hpp"

namespace rbcflow::lattice {

struct StepStatus {
  std::int64_t steps_done;
  int code;  // 0 ok, 1 nan, 2 mach > 0.3
  double max_mach;
};

// Lattice Mach number above which run() stops (|u| / c_s).
constexpr double kMachLimit = 0.3;

template <class T>
class Lattice {
 public:
  Lattice(int nx, int ny, int nz, Collision c, double magic = 3.0 / 16.0);

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  int nz() const { return nz_; }
  std::int64_t size() const { return n_; }
  Collision collision() const { return collision_; }
  double magic() const { return magic_; }

  T* force_data() { return force_.data(); }  // n*3, AoS, lattice units; constant during a step
  const T* force_data() const { return force_.data(); }
  std::uint8_t* phase_data() { return phase_.data(); }  // n
  const std::uint8_t* phase_data() const { return phase_.data(); }

  void set_tau(int phase, double tau);
  double tau(int phase) const { return tau_[phase]; }
  void set_walls_z(bool enabled, const double u_lo[3], const double u_hi[3]);
  bool walls_z() const { return walls_; }

  void init_equilibrium(double rho, const double u[3]);
  void init_equilibrium_fields(const double* rho, const double* u);

  StepStatus run(std::int64_t n);

  // Pre-collision density and force-corrected velocity u = (sum f c + F/2) / rho at one node,
  // whatever the storage parity.
  void node_macroscopic(std::int64_t idx, double& rho, double u[3]) const;
  // The same velocity for the nodes k0 .. k0 + len - 1 of the z line (i, j), into u[3 * len]
  // (0 <= k0, k0 + len <= nz): the IBM interpolation reads whole rows of its support block, and
  // along a row the populations of each direction are contiguous, so this loop vectorises. Each
  // node sums its directions in the order of node_macroscopic.
  void line_velocity(int i, int j, int k0, int len, double* u) const;
  // Prefetches what line_velocity(i, j, k0, len) will read: 19 short runs in 19 different lines
  // (and the force), which the hardware prefetchers cannot predict; on a lattice in the
  // last-level cache each row's reads otherwise wait out the cache latency one row at a time.
  void prefetch_line_velocity(int i, int j, int k0, int len) const;
  void macroscopic(double* rho, double* u) const;

  std::int64_t time_step() const { return time_step_; }
  void set_time_step(std::int64_t t) { time_step_ = t; }

  // Canonical populations f_q(x) (unshifted, double), layout f[q * n + idx], independent of parity.
  void get_populations(double* f) const;
  void set_populations(const double* f);
  // The stored (shifted) values and the AA parity exactly as they are, for bit-identical
  // checkpoint/restart (get_populations adds w_q back, which rounds): storage_size() doubles.
  std::int64_t storage_size() const { return std::int64_t(d3q19::Q) * stride_; }
  void get_storage(double* s, bool& odd) const;
  void set_storage(const double* s, bool odd);

 private:
  // Per-node inputs of the kernel for a run of nodes (a z line, or the rest of one).
  struct NodeArrays {
    std::vector<T> fx, fy, fz, om_plus, om_minus, usq;
    void resize(std::size_t m);
  };
  // Odd step: a line's interior runs in whole vectors of kVec nodes; the rest (up to kVec - 1
  // interior nodes and the two end nodes) is copied into a buffer, and the buffers of
  // consecutive lines are collided together as one more run once it holds kRest nodes.
  static constexpr int kVec = int(64 / sizeof(T));  // one 512-bit vector
  static constexpr int kRest = 4 * kVec;  // buffer capacity, >= kVec + 1
  // Where the buffered nodes of one line go back to: its slot pointers (the leftover interior
  // nodes) and its end nodes' addresses, and where its nodes start in the buffer.
  struct BufferedLine {
    T* slot[19];
    T* end_addr[2][19];
    int first;
  };
  // Nodes per run of the local (even) step, which ignores the z lines: a multiple of kVec,
  // small enough that the run's six per-node input arrays stay in L1 until the collision.
  static constexpr int kChunk = 32 * kVec;
  // One per thread, each on its own cache lines: the threads write their stability counters
  // (and buffer bookkeeping) once per line, and adjacent scratches shared a line (false sharing,
  // measured as a 10-50 % slower streaming step at two threads).
  struct alignas(128) Scratch {
    NodeArrays chunk;     // kChunk
    NodeArrays line;      // nz
    NodeArrays rest;      // kRest
    std::vector<T> rest_h;  // Q * kRest: population q of buffered node m at q * kRest + m
    std::vector<BufferedLine> rest_lines;  // the lines whose nodes are in the buffer
    double max_usq = 0.0;
    std::int64_t n_nan = 0, n_fast = 0;
  };

  // Below this many nodes a step runs on the calling thread alone (same bits either way):
  // 16^3 nodes take about 40 us per step, comparable with an OpenMP fork/join.
  static constexpr std::int64_t kParallelMinNodes = 16384;
  bool parallel_step() const { return n_ >= kParallelMinNodes; }
  std::int64_t line_index(int i, int j) const { return (std::int64_t(i) * ny_ + j) * nz_; }
  int wrap_x(int i) const { return i < 0 ? i + nx_ : (i >= nx_ ? i - nx_ : i); }
  int wrap_y(int j) const { return j < 0 ? j + ny_ : (j >= ny_ ? j - ny_ : j); }
  T incoming(std::int64_t idx, int q) const;  // pre-collision shifted h_q at idx
  // Force components and relaxation rates of the nodes base .. base + len - 1 into a.
  void prepare_line(std::int64_t base, int len, NodeArrays& a) const;
  template <Collision C, Swap S>
  void collide_line(T* const* slot, int k_begin, int k_end, NodeArrays& a, Scratch& s) const;
  // The stability reduction over a.usq[k_begin, k_end) into s.
  void reduce_stability(const NodeArrays& a, int k_begin, int k_end, Scratch& s) const;
  template <Collision C>
  void step_even(std::vector<Scratch>& scratch);
  template <Collision C>
  void step_odd(std::vector<Scratch>& scratch);


  int nx_, ny_, nz_;
  std::int64_t n_;
  std::int64_t stride_;  // elements between the arrays of two directions (>= n_, padded)
  Collision collision_;
  double magic_;
  std::vector<T> f_;
  std::vector<T> force_;
  std::vector<std::uint8_t> phase_;
  double tau_[256];
  T omega_plus_[256];
  T omega_minus_[256];
  bool walls_ = false;
  double u_lo_[3] = {0, 0, 0};
  double u_hi_[3] = {0, 0, 0};
  bool odd_ = false;  // storage parity: true after an even-parity (local) step
  std::int64_t time_step_ = 0;
  std::vector<Scratch> scratch_;
};

extern template class Lattice<float>;
extern template class Lattice<double>;

}  // namespace rbcflow::lattice
