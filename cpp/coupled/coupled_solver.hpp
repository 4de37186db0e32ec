// The coupled immersed-boundary lattice-Boltzmann time loop (MODEL.md section 6).
//
// One step: membrane forces (elastic + bending + viscous + external load) -> spread to the lattice
// -> LBM collide and stream with Guo forcing -> interpolate the fluid velocity at the vertices ->
// move the vertices (no-slip, x += u dt) -> every N steps reclassify inside/outside nodes and set
// tau_in there. All in lattice units; Python owns the SI mapping.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "common/launch.hpp"
#include "common/threads.hpp"
#include "geometry/inside.hpp"
#include "ibm/interpolate.hpp"
#include "ibm/grid.hpp"
#include "ibm/kernels.hpp"
#include "ibm/spread.hpp"
#include "lattice/lattice.hpp"
#include "membrane/membrane.hpp"

namespace rbcflow::coupled {

// Why a run stopped early. The lattice's own codes (1 NaN, 2 Mach) come first.
enum StopCode : int {
  kOk = 0,
  kFluidNaN = 1,
  kFluidMach = 2,
  kVertexNaN = 3,
  kVertexLeftBox = 4,
};

// Whether run() overlaps the membrane and the spreading with the fluid (docs/performance.md,
// "Overlapping the membrane with the fluid"). The bits are the same either way, so Auto may
// choose by the clock: it times blocks of steps both ways, alternated, keeps the faster, and
// times them again now and then (the machine's speed drifts).
enum class Overlap : int { Off = 0, On = 1, Auto = 2 };

// Wall time spent in each part of the step since construction (or reset), seconds.
struct StepTimings {
  // With the overlap (CoupledSolver::run) membrane and spread are thread 0's time inside the
  // fluid's: fluid is then the wall time of the whole overlapped phase.
  double fluid = 0, membrane = 0, spread = 0, interpolate = 0, classify = 0;
  // Whole steps, each from its start to the end of its classification: what the parts sum to
  // without the overlap (with it, membrane and spread also lie inside fluid).
  double step = 0;
  std::int64_t steps = 0, overlapped_steps = 0;
};

struct RunStatus {
  std::int64_t steps_done = 0;
  int code = kOk;
  double max_mach = 0.0;
};

// Phases of the fluid nodes: outside (plasma) and inside (cytoplasm).
constexpr std::uint8_t kOutside = 0;
constexpr std::uint8_t kInside = 1;

template <class T>
class CoupledSolver {
 public:
  CoupledSolver(lattice::Lattice<T>& lat, membrane::Membrane& mem, std::int64_t nt,
                const std::int32_t* tri, const double* x0, ibm::Kernel kernel, bool walls_z,
                int classify_every)
      : lat_(lat),
        mem_(mem),
        nv_(mem.nv()),
        tri_(tri, tri + 3 * nt),
        x_(x0, x0 + 3 * mem.nv()),
        x_spread_(3 * mem.nv(), 0.0),
        f_(3 * mem.nv(), 0.0),
        f_ext_(3 * mem.nv(), 0.0),
        u_(3 * mem.nv(), 0.0),
        kernel_(kernel),
        grid_{lat.nx(), lat.ny(), lat.nz(), !walls_z},
        classify_every_(classify_every < 1 ? 1 : classify_every) {
    classify();
  }

  std::int64_t nv() const { return nv_; }
  double* positions() { return x_.data(); }
  const double* vertex_forces() const { return f_.data(); }
  const double* vertex_velocities() const { return u_.data(); }
  double* external_forces() { return f_ext_.data(); }
  std::int64_t steps() const { return steps_; }
  const std::vector<std::int64_t>& inside_nodes() const { return inside_; }

  // A body-force density for the plasma (lattice units, n*3), scaled by factor[phase] at each
  // node: the four-roll mill force is proportional to the local viscosity (MODEL.md section 7).
  // An empty field switches the body force off.
  void set_body_force(const std::vector<double>& body, double factor_outside,
                      double factor_inside) {
    const std::int64_t n = std::int64_t(grid_.nx) * grid_.ny * grid_.nz;
    if (!body.empty() && std::int64_t(body.size()) != 3 * n)
      throw std::invalid_argument("body force must have nx*ny*nz*3 entries");
    body_.assign(body.begin(), body.end());
    factor_[kOutside] = factor_outside;
    factor_[kInside] = factor_inside;
    // A field constant along z (the four-roll mill's) lets the lattice compute the background
    // force beyond the support block instead of reading it, as for no body force: the planes
    // outside the block then stream 12 (float32) or 24 bytes a node less (same bits).
    body_lines_ = !body_.empty() && constant_along_z(body_);
    if (body_lines_) {
      const std::int64_t lines = std::int64_t(grid_.nx) * grid_.ny;
      std::vector<double> line(static_cast<std::size_t>(3 * lines));
      for (std::int64_t l = 0; l < lines; ++l)
        for (int c = 0; c < 3; ++c) line[3 * l + c] = body_[3 * (l * grid_.nz) + c];
      double scale[256];
      for (int p = 0; p < 256; ++p) scale[p] = p == kInside ? factor_inside : factor_outside;
      lat_.set_background_lines(line.data(), scale);
    } else {
      lat_.set_background_lines(nullptr, nullptr);
    }
    T* force = lat_.force_data();
    const std::uint8_t* phase = lat_.phase_data();
    launch(n, [&](index_t idx) { set_background_force(force, phase, idx); });
    have_spread_ = false;
  }

  // Reclassify the nodes now (also done every classify_every steps inside run()).
  void classify() {
    previous_.swap(inside_);
    geometry::classify_inside(grid_.nx, grid_.ny, grid_.nz, nv_, x_.data(),
                              std::int64_t(tri_.size() / 3), tri_.data(), lat_.phase_data(),
                              kInside, kOutside, previous_, inside_);
    if (!body_.empty()) {
      // Nodes whose phase changed get their body force rescaled; both lists are sorted.
      T* force = lat_.force_data();
      const std::uint8_t* phase = lat_.phase_data();
      std::size_t a = 0, b = 0;
      while (a < previous_.size() || b < inside_.size()) {
        std::int64_t idx;
        if (b == inside_.size() || (a < previous_.size() && previous_[a] < inside_[b])) {
          idx = previous_[a++];
        } else if (a == previous_.size() || inside_[b] < previous_[a]) {
          idx = inside_[b++];
        } else {
          ++a;
          ++b;
          continue;
        }
        set_background_force(force, phase, idx);
      }
    }
  }

  // Restores what a checkpoint saved: the step count and the inside-node list behind the phase
  // field. The force field is rebuilt from the background and the next step's spreading, which
  // gives the same bits as the uninterrupted run (the restore pass only ever rewrites support
  // nodes with their background value).
  void restore(std::int64_t steps, const std::vector<std::int64_t>& inside) {
    std::uint8_t* phase = lat_.phase_data();
    for (std::int64_t idx : inside_) phase[idx] = kOutside;
    for (std::int64_t idx : inside) phase[idx] = kInside;
    inside_ = inside;
    steps_ = steps;
    T* force = lat_.force_data();
    const std::int64_t n = std::int64_t(grid_.nx) * grid_.ny * grid_.nz;
    launch(n, [&](index_t idx) { set_background_force(force, phase, idx); });
    have_spread_ = false;
  }

  // Membrane forces at the current positions (elastic + bending + viscous + external). The
  // viscous state advances by one step, so this is called exactly once per time step.
  void compute_forces() { mem_.step_forces(x_.data(), 1.0, f_ext_.data(), f_.data()); }

  RunStatus run(std::int64_t n_steps) {
    using clock = std::chrono::steady_clock;
    auto seconds = [](clock::time_point a, clock::time_point b) {
      return std::chrono::duration<double>(b - a).count();
    };
    RunStatus st;
    T* force = lat_.force_data();
    const std::uint8_t* phase = lat_.phase_data();
    for (std::int64_t s = 0; s < n_steps; ++s) {
      const auto t0 = clock::now();
      auto t1 = t0, t2 = t0;
      lattice::StepStatus ls{};
      bool overlapped = false;
      int hold_first = 0, hold_count = 0;
      // (Auto, once it has chosen not to, skips even the test.)
      const bool consider = overlap_ == Overlap::On ||
                            (overlap_ == Overlap::Auto && (tune_block_ < kTuneBlocks || auto_on_));
      const bool eligible = consider && overlap_planes(hold_first, hold_count);
      if (eligible && overlap_wanted()) {
        // The membrane and the spreading on thread 0, while the others sweep the planes beyond
        // the cell's reach; then all sweep the rest (docs/performance.md, "Overlapping the
        // membrane with the fluid"). The same bits as the sequential step below.
        const bool restore_rows = have_spread_;  // overlap_planes: the last block is valid
        parallel_region([&] {
          if (thread_num() == 0) {
            compute_forces();
            t1 = clock::now();
            spread(force, phase, restore_rows);
            if (background_known() && cur_.valid)
              lat_.set_force_planes(static_cast<int>(ibm::wrap(cur_.lo[0], grid_.nx)),
                                    static_cast<int>(cur_.b[0]));
            lat_.split_release_held();
            t2 = clock::now();
            // (a team of one, should the runtime give fewer threads than asked: it sets up too)
            if (team_size() == 1) lat_.split_setup(hold_first, hold_count, !background_known());
          } else if (thread_num() == 1) {
            lat_.split_setup(hold_first, hold_count, !background_known());
          }
          lat_.split_work();
#pragma omp barrier
          const lattice::StepStatus r = lat_.split_end();
#pragma omp master
          ls = r;
        });
        x_spread_ = x_;
        have_spread_ = true;
        overlapped = true;
        ++timings_.overlapped_steps;
      } else {
        compute_forces();
        t1 = clock::now();
        // The supports of this step's vertices: spreading now and interpolation after the LBM
        // step both act at these positions. The background force goes back where the last step
        // spread vertex forces: row by row over the last block (inside the spreading's parallel
        // region), or vertex by vertex after a cell as large as the box (rare).
        const bool restore_rows = have_spread_ && prev_.valid;
        if (have_spread_ && !prev_.valid)
          for_each_support(x_spread_.data(),
                           [&](std::int64_t idx) { set_background_force(force, phase, idx); });
        spread(force, phase, restore_rows);
        x_spread_ = x_;
        have_spread_ = true;
        t2 = clock::now();

        // Beyond this step's support block the field is the background (the last block's rows
        // were restored above): zero, or the body force along z lines. The other planes'
        // collisions need not read it.
        if (background_known() && cur_.valid)
          lat_.set_force_planes(static_cast<int>(ibm::wrap(cur_.lo[0], grid_.nx)),
                                static_cast<int>(cur_.b[0]));
        ls = lat_.run(1);
      }
      lat_.set_force_planes(0, grid_.nx);
      const auto t3 = clock::now();
      timings_.membrane += seconds(t0, t1);
      timings_.spread += seconds(t1, t2);
      timings_.fluid += seconds(overlapped ? t0 : t2, t3);
      st.max_mach = ls.max_mach;
      if (ls.code != 0) {
        st.code = ls.code;
        return st;
      }
      // The vertices move with the fluid, x += u (no-slip), in the interpolation's own loop.
      const VertexCheck moved = interpolate_and_move();
      std::swap(prev_, cur_);
      const auto t4 = clock::now();
      timings_.interpolate += seconds(t3, t4);
      timings_.step += seconds(t0, t4);
      if (overlap_ == Overlap::Auto) tune(eligible, overlapped, seconds(t0, t4));
      ++steps_;
      ++timings_.steps;
      ++st.steps_done;
      if (!moved.finite) {
        st.code = kVertexNaN;
        return st;
      }
      if (!grid_.periodic_z && !moved.in_gap) {
        st.code = kVertexLeftBox;
        return st;
      }
      if (steps_ % classify_every_ == 0) {
        classify();
        const double c = seconds(t4, clock::now());
        timings_.classify += c;
        timings_.step += c;
      }
    }
    return st;
  }

  const StepTimings& timings() const { return timings_; }

  // Off: every part runs on the whole team in turn. Auto (the default) restarts its timing.
  void set_overlap(Overlap mode) {
    overlap_ = mode;
    tune_block_ = 0;
    tune_steps_ = 0;
    tune_on_.clear();
    tune_off_.clear();
    since_tune_ = 0;
  }
  Overlap overlap() const { return overlap_; }
  // Auto's current choice: true while it overlaps (also while it is timing both ways).
  bool overlap_chosen() const { return auto_on_; }
  // Auto's last timing of both ways (seconds per step; zeros before the first).
  struct TuneRecord {
    double mean_on = 0, mean_off = 0, median_on = 0, median_off = 0;
  };
  const TuneRecord& last_tune() const { return last_tune_; }

  // Lattice nodes the last step's spreading and interpolation passed over (the rows' z ranges of
  // the support block; 0 when the cell spans the box and the direct path ran): what the
  // benchmark's byte counts of those parts are made of.
  std::int64_t support_block_nodes() const {
    const Block& blk = prev_;  // swapped in at the end of the step
    if (!blk.valid) return 0;
    std::int64_t n = 0;
    for (std::size_t r = 0; r < blk.row_lo.size(); ++r)
      if (blk.row_hi[r] >= blk.row_lo[r]) n += blk.row_hi[r] - blk.row_lo[r] + 1;
    return n;
  }
  void reset_timings() { timings_ = StepTimings{}; }

  // Half the kernel support: a vertex must stay this far inside the walls.
  double kernel_half_width() const { return 0.5 * static_cast<int>(kernel_); }

 private:
  // The lattice knows the force beyond the support block without reading it: zero, or a body
  // force constant along z (set_body_force).
  bool background_known() const { return body_.empty() || body_lines_; }
  bool constant_along_z(const std::vector<double>& f) const {
    const std::int64_t lines = std::int64_t(grid_.nx) * grid_.ny, nz = grid_.nz;
    for (std::int64_t l = 0; l < lines; ++l)
      for (std::int64_t k = 1; k < nz; ++k)
        for (int c = 0; c < 3; ++c)
          if (f[3 * (l * nz + k) + c] != f[3 * (l * nz) + c]) return false;
    return true;
  }

  void set_background_force(T* force, const std::uint8_t* phase, std::int64_t idx) const {
    if (body_.empty()) {
      force[3 * idx] = force[3 * idx + 1] = force[3 * idx + 2] = T(0);
    } else {
      // A select of two scalars, not an indexed load: vectorised, the latter is a gather, which
      // is microcoded on this machine (see lookup_rates_scalar in cpp/lattice).
      const double s = phase[idx] == kInside ? factor_[kInside] : factor_[kOutside];
      force[3 * idx] = T(s * body_[3 * idx]);
      force[3 * idx + 1] = T(s * body_[3 * idx + 1]);
      force[3 * idx + 2] = T(s * body_[3 * idx + 2]);
    }
  }

  // The nodes in the kernel supports of all vertices, as one z range per row (fixed x and y) of
  // the supports' bounding box (unwrapped coordinates; a block is valid when it is no larger
  // than the box, so its nodes are distinct lattice nodes). The vertices share nodes (2-8 times
  // for the 2-point kernel, ~10 for the 4-point one), so spreading into the block and computing
  // each node's velocity once for the interpolation saves most of the scattered memory traffic.
  // A row's range may include nodes between two supports (inside a thin cell): there the block
  // holds a zero force (f + 0 = f exactly) and a velocity nobody reads, and contiguous ranges
  // keep every pass over the block a vector loop.
  struct Block {
    bool valid = false;
    std::int64_t lo[3] = {0, 0, 0}, b[3] = {0, 0, 0}, nb = 0;
    std::vector<std::int32_t> row_lo, row_hi;  // per row: first and last z index (block) in use
    std::vector<std::int64_t> first;           // per vertex: first support node along x, y, z
    std::vector<double> weights;               // per vertex: 4 kernel weights along x, y, z
  };

  // Calls visit(m, idx, len) for the runs of one block row's range that are contiguous in the
  // lattice (a periodic z range wraps at most once): m is the first node's index in the block,
  // idx its lattice node, len the run's length.
  template <class Visit>
  void visit_row(const Block& blk, std::int64_t row, Visit&& visit) const {
    const std::int64_t k_lo = blk.row_lo[row], k_hi = blk.row_hi[row];
    if (k_lo > k_hi) return;
    const std::int64_t i = ibm::wrap(blk.lo[0] + row / blk.b[1], grid_.nx);
    const std::int64_t j = ibm::wrap(blk.lo[1] + row % blk.b[1], grid_.ny);
    const std::int64_t base = ibm::node_index(grid_, i, j, 0);
    for (std::int64_t kc = k_lo; kc <= k_hi;) {
      const std::int64_t k = grid_.periodic_z ? ibm::wrap(blk.lo[2] + kc, grid_.nz) : blk.lo[2] + kc;
      const std::int64_t len = std::min(k_hi - kc + 1, std::int64_t(grid_.nz) - k);
      visit(row * blk.b[2] + kc, base + k, len);
      kc += len;
    }
  }

  void restore_row(const Block& blk, std::int64_t row, T* force, const std::uint8_t* phase) const {
    visit_row(blk, row, [&](std::int64_t, std::int64_t idx, std::int64_t len) {
      if (body_.empty()) {
        T* f = force + 3 * idx;
        for (std::int64_t m = 0; m < 3 * len; ++m) f[m] = T(0);
      } else {
        for (std::int64_t m = 0; m < len; ++m) set_background_force(force, phase, idx + m);
      }
    });
  }

  // Builds this step's block (cur_) and spreads the vertex forces into it, in one parallel
  // region: each vertex's kernel weights and first support node (a loop over the vertices),
  // the bounding box (a min/max over the threads' partial boxes), then per fixed vertex range
  // its rows' z ranges and its vertices spread in index order into its own copy of the block,
  // then the copies summed in range order and added to the force field, row by row. Every
  // result is independent of the thread count: the weights are per vertex, the ranges and the
  // box are minima and maxima, and the sums run in a fixed order. Returns false
  // (and spreads nothing) when the block would be larger than the box: the caller goes direct.
  bool build_and_spread(T* force, const std::uint8_t* phase, bool restore) {
    switch (kernel_) {
      case ibm::Kernel::Peskin2:
        return build_and_spread_w<2>(force, phase, restore);
      case ibm::Kernel::Peskin3:
        return build_and_spread_w<3>(force, phase, restore);
      case ibm::Kernel::Peskin4:
        return build_and_spread_w<4>(force, phase, restore);
    }
    return false;
  }

  template <int W>
  bool build_and_spread_w(T* force, const std::uint8_t* phase, bool restore) {
    Block& blk = cur_;
    const int n[3] = {grid_.nx, grid_.ny, grid_.nz};
    const int nth = max_threads();
    box_.assign(static_cast<std::size_t>(6 * nth), 0);
    blk.first.resize(static_cast<std::size_t>(3 * nv_));
    blk.weights.resize(static_cast<std::size_t>(12 * nv_));
    parallel_region([&] {
      // Kernel weights and first support nodes (absolute) of this step, for the spreading now
      // and the interpolation after the LBM step: the positions do not move in between.
      std::int64_t lo[3], hi[3];
      for (int c = 0; c < 3; ++c) {
        lo[c] = ibm::support_first(kernel_, x_[c]);
        hi[c] = lo[c] + W - 1;
      }
      team_for(nv_, [&](index_t v) {
        std::int64_t* first = &blk.first[3 * v];
        for (int c = 0; c < 3; ++c) {
          first[c] = ibm::weights_1d(kernel_, x_[3 * v + c], &blk.weights[12 * v + 4 * c]);
          lo[c] = std::min(lo[c], first[c]);
          hi[c] = std::max(hi[c], first[c] + W - 1);
        }
      });
      {
        std::int64_t* mine = &box_[6 * thread_num()];
        for (int c = 0; c < 3; ++c) {
          mine[c] = lo[c];
          mine[3 + c] = hi[c];
        }
      }
#pragma omp barrier
#pragma omp single
      {
        const int team = team_size();
        std::int64_t top[3];
        for (int c = 0; c < 3; ++c) {
          blk.lo[c] = box_[c];
          top[c] = box_[3 + c];
          for (int t = 1; t < team; ++t) {
            blk.lo[c] = std::min(blk.lo[c], box_[6 * t + c]);
            top[c] = std::max(top[c], box_[6 * t + 3 + c]);
          }
        }
        blk.valid = true;
        for (int c = 0; c < 3; ++c) {
          blk.b[c] = top[c] - blk.lo[c] + 1;
          if (blk.b[c] > n[c]) blk.valid = false;  // a cell as large as the box: go direct
        }
        if (blk.valid) {
          blk.nb = blk.b[0] * blk.b[1] * blk.b[2];
          const std::size_t rows = static_cast<std::size_t>(blk.b[0] * blk.b[1]);
          blk.row_lo.resize(rows);
          blk.row_hi.resize(rows);
          // new entries are zero, and so are the old ones (see below)
          fparts_.resize(static_cast<std::size_t>(kSpreadParts * 3 * blk.nb));
          rparts_.resize(static_cast<std::size_t>(kSpreadParts * 2) * rows);
        }
      }  // implicit barrier: every thread sees the block's shape
      if (!blk.valid) return;
      if (restore)
        team_for_nowait(prev_.b[0] * prev_.b[1],
                        [&](index_t row) { restore_row(prev_, row, force, phase); });
      // Each of kSpreadParts fixed vertex ranges spreads into its own copy of the block: a
      // thread reads only the forces and weights of the vertices it computed (data the other
      // cores hold costs more here than the arithmetic), and the copies are summed in range
      // order, so the bits do not depend on the thread count. The copies are all zero between
      // steps: the sum zeroes what it read, which is every entry a range wrote.
      const std::int64_t rows = blk.b[0] * blk.b[1];
      const std::int64_t stride = 3 * blk.nb;
      team_for(kSpreadParts, [&](index_t p) {
        double* fb = &fparts_[static_cast<std::size_t>(p * stride)];
        std::int32_t* rlo = &rparts_[static_cast<std::size_t>(2 * p * rows)];
        std::int32_t* rhi = rlo + rows;
        std::fill(rlo, rlo + rows, std::int32_t(blk.b[2]));
        std::fill(rhi, rhi + rows, -1);
        const std::int64_t v0 = nv_ * p / kSpreadParts, v1 = nv_ * (p + 1) / kSpreadParts;
        for (std::int64_t v = v0; v < v1; ++v) {
          const std::int64_t fi = blk.first[3 * v] - blk.lo[0];
          const std::int64_t fj = blk.first[3 * v + 1] - blk.lo[1];
          const std::int64_t fk = blk.first[3 * v + 2] - blk.lo[2];
          const double* wx = &blk.weights[12 * v];
          const double* wy = wx + 4;
          const double* wz = wx + 8;
          // The z row of the stencil is 3 W contiguous doubles: one vector expression.
          double wzr[3 * W], Fr[3 * W];
          for (int c = 0; c < W; ++c)
            for (int d = 0; d < 3; ++d) {
              wzr[3 * c + d] = wz[c];
              Fr[3 * c + d] = f_[3 * v + d];
            }
          const std::int32_t z_lo = static_cast<std::int32_t>(fk);
          const std::int32_t z_hi = z_lo + W - 1;
          for (int a = 0; a < W; ++a) {
            for (int bb = 0; bb < W; ++bb) {
              const std::size_t r = static_cast<std::size_t>((fi + a) * blk.b[1] + fj + bb);
              rlo[r] = std::min(rlo[r], z_lo);
              rhi[r] = std::max(rhi[r], z_hi);
              const double wxy = wx[a] * wy[bb];
              double* row = fb + 3 * (r * blk.b[2] + fk);
#pragma omp simd
              for (int m = 0; m < 3 * W; ++m) row[m] += (wxy * wzr[m]) * Fr[m];
            }
          }
        }
      });
      team_for(rows, [&](index_t row) {
        std::int32_t lo = std::int32_t(blk.b[2]), hi = -1;
        for (int p = 0; p < kSpreadParts; ++p) {
          lo = std::min(lo, rparts_[static_cast<std::size_t>(2 * p * rows + row)]);
          hi = std::max(hi, rparts_[static_cast<std::size_t>((2 * p + 1) * rows + row)]);
        }
        blk.row_lo[static_cast<std::size_t>(row)] = lo;
        blk.row_hi[static_cast<std::size_t>(row)] = hi;
        visit_row(blk, row, [&](std::int64_t m, std::int64_t idx, std::int64_t len) {
          T* f = force + 3 * idx;
          double* fb = &fparts_[static_cast<std::size_t>(3 * m)];
#pragma omp simd
          for (std::int64_t q = 0; q < 3 * len; ++q) {
            double sum = fb[q];
            for (int p = 1; p < kSpreadParts; ++p) sum += fb[q + p * stride];
            f[q] = T(double(f[q]) + sum);
            for (int p = 0; p < kSpreadParts; ++p) fb[q + p * stride] = 0.0;
          }
        });
      });
    });
    return blk.valid;
  }

  // Auto's blocks of steps: kTuneBlocks of kTuneSteps, off and on in the order ABBA ABBA (a
  // linear drift of the machine cancels), every kRetuneSteps steps; only steps that can
  // overlap count. Blocks of 50 steps last 20-200 ms on the examples' cells, and the 200 steps
  // of each way are compared by their median (with 25-step blocks the choice on the four-roll
  // example and at R = 14 was a coin toss on this machine).
  static constexpr int kTuneSteps = 50, kTuneBlocks = 8;
  static constexpr std::int64_t kRetuneSteps = 50000;
  bool tune_block_on(int b) const { return ((b + 1) / 2) % 2 == 1; }
  bool overlap_wanted() const {
    if (overlap_ != Overlap::Auto) return overlap_ == Overlap::On;
    return tune_block_ < kTuneBlocks ? tune_block_on(tune_block_) : auto_on_;
  }
  void tune(bool eligible, bool overlapped, double step_seconds) {
    if (tune_block_ >= kTuneBlocks) {
      if (++since_tune_ >= kRetuneSteps) {
        tune_block_ = 0;
        since_tune_ = 0;
      }
      return;
    }
    if (!eligible || overlapped != tune_block_on(tune_block_)) return;
    (overlapped ? tune_on_ : tune_off_).push_back(step_seconds);
    if (++tune_steps_ < kTuneSteps) return;
    tune_steps_ = 0;
    if (++tune_block_ < kTuneBlocks) return;
    // The median of each way's step times, not the mean: on this machine single steps take up
    // to twice as long within seconds (docs/performance.md), and a few such steps in one way's
    // blocks would decide. The overlap must win by 2 %: on a tie the sequential step, the
    // simpler path.
    auto median = [](std::vector<double>& t) {
      const std::size_t k = t.size() / 2;
      std::nth_element(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(k), t.end());
      return t[k];
    };
    auto mean = [](const std::vector<double>& t) {
      double sum = 0.0;
      for (double v : t) sum += v;
      return sum / static_cast<double>(t.size());
    };
    last_tune_ = {mean(tune_on_), mean(tune_off_), median(tune_on_), median(tune_off_)};
    auto_on_ = last_tune_.median_on < 0.98 * last_tune_.median_off;
    tune_on_.clear();
    tune_off_.clear();
  }

  // The block's spreading, or the direct one (a cell as large as the box along y or z).
  void spread(T* force, const std::uint8_t* phase, bool restore_rows) {
    if (!build_and_spread(force, phase, restore_rows)) {
      if (restore_rows)
        launch(prev_.b[0] * prev_.b[1], [&](index_t row) { restore_row(prev_, row, force, phase); });
      ibm::spread_forces<T>(grid_, kernel_, nv_, x_.data(), f_.data(), force);
    }
  }

  // Whether this step overlaps the membrane with the fluid, and the x planes it must hold back
  // until the spreading is done (hold_first .. hold_first + hold_count - 1, unwrapped): those
  // of this step's supports and of the last step's block, whose rows the spreading restores,
  // and one more on either side. With no force outside them (or only the body force, which
  // the spreading does not touch there) the other planes' collisions do not depend on this
  // step's membrane. Needs two threads, a lattice large enough for run() to use them, the last
  // block (when there was a last spreading) and two free planes.
  bool overlap_planes(int& hold_first, int& hold_count) const {
    if (max_threads() < 2 || !lat_.parallel_step() || (have_spread_ && !prev_.valid)) return false;
    const int W = static_cast<int>(kernel_);
    std::int64_t lo = ibm::support_first(kernel_, x_[0]), hi = lo;
    for (std::int64_t v = 0; v < nv_; ++v) {
      const std::int64_t f = ibm::support_first(kernel_, x_[3 * v]);
      lo = std::min(lo, f);
      hi = std::max(hi, f);
    }
    hi += W - 1;
    if (have_spread_) {
      lo = std::min(lo, prev_.lo[0]);
      hi = std::max(hi, prev_.lo[0] + prev_.b[0] - 1);
    }
    lo -= 1;
    hi += 1;
    if (hi - lo + 1 > std::int64_t(grid_.nx) - 2) return false;
    hold_first = static_cast<int>(ibm::wrap(lo, grid_.nx));
    hold_count = static_cast<int>(hi - lo + 1);
    return true;
  }

  // What the vertices' move found: all positions finite, and (with walls) every vertex still at
  // least half a kernel width inside them.
  struct VertexCheck {
    bool finite = true, in_gap = true;
  };

  // Vertex v moves with the fluid velocity interpolated there: x += u (no-slip).
  void move_vertex(std::int64_t v, VertexCheck& chk) {
    for (int d = 0; d < 3; ++d) {
      x_[3 * v + d] += u_[3 * v + d];
      chk.finite = chk.finite && std::isfinite(x_[3 * v + d]);
    }
    const double z = x_[3 * v + 2];
    const double gap = kernel_half_width();
    chk.in_gap = chk.in_gap && z >= -0.5 + gap && z <= grid_.nz - 0.5 - gap;
  }

  // u at every vertex, u = sum over its support of delta * u_node (MODEL.md section 6): each
  // support node's velocity computed once into the block, then every vertex sums its stencil
  // and moves.
  VertexCheck interpolate_and_move() {
    const Block& blk = cur_;
    if (!blk.valid) {
      ibm::interpolate_velocity(
          grid_, kernel_, nv_, x_.data(),
          [this](std::int64_t idx, double* u) {
            double rho;
            lat_.node_macroscopic(idx, rho, u);
          },
          u_.data());
      VertexCheck chk;
      for (std::int64_t v = 0; v < nv_; ++v) move_vertex(v, chk);
      return chk;
    }
    switch (kernel_) {
      case ibm::Kernel::Peskin2:
        return interpolate_block_w<2>();
      case ibm::Kernel::Peskin3:
        return interpolate_block_w<3>();
      case ibm::Kernel::Peskin4:
        return interpolate_block_w<4>();
    }
    return {};
  }

  template <int W>
  VertexCheck interpolate_block_w() {
    const Block& blk = cur_;
    ublock_.resize(static_cast<std::size_t>(3 * blk.nb));
    checks_.assign(static_cast<std::size_t>(max_threads()), VertexCheck{});
    const bool prefetch_rows = lat_.prefetch_rows();
    parallel_region([&] {
      // Row by row along z over the row's range (the lattice's z lines are contiguous, so each
      // run is one vectorised line_velocity call).
      const std::int64_t rows = blk.b[0] * blk.b[1];
      team_for(rows, [&](index_t row) {
        // The rows are independent, so the next rows' reads are fetched while this one computes
        // (on lattices beyond half the last-level cache: Lattice::prefetch_rows).
        constexpr int kAhead = 2;
        if (prefetch_rows && row + kAhead < rows) {
          const std::int64_t r = row + kAhead;
          if (blk.row_lo[r] <= blk.row_hi[r]) {
            const std::int64_t k = grid_.periodic_z ? ibm::wrap(blk.lo[2] + blk.row_lo[r], grid_.nz)
                                                    : blk.lo[2] + blk.row_lo[r];
            const std::int64_t len =
                std::min<std::int64_t>(blk.row_hi[r] - blk.row_lo[r] + 1, grid_.nz - k);
            lat_.prefetch_line_velocity(static_cast<int>(ibm::wrap(blk.lo[0] + r / blk.b[1], grid_.nx)),
                                        static_cast<int>(ibm::wrap(blk.lo[1] + r % blk.b[1], grid_.ny)),
                                        static_cast<int>(k), static_cast<int>(len));
          }
        }
        const int i = static_cast<int>(ibm::wrap(blk.lo[0] + row / blk.b[1], grid_.nx));
        const int j = static_cast<int>(ibm::wrap(blk.lo[1] + row % blk.b[1], grid_.ny));
        visit_row(blk, row, [&](std::int64_t m, std::int64_t idx, std::int64_t len) {
          const int k = static_cast<int>(idx - ibm::node_index(grid_, i, j, 0));
          lat_.line_velocity(i, j, k, static_cast<int>(len), &ublock_[3 * m]);
        });
      });
      VertexCheck chk;  // this thread's, stored once at the end (no false sharing)
      team_for_nowait(nv_, [&](index_t v) {
        const double* wx = &blk.weights[12 * v];
        const double* wy = wx + 4;
        const double* wz = wx + 8;
        const std::int64_t fi = blk.first[3 * v] - blk.lo[0], fj = blk.first[3 * v + 1] - blk.lo[1],
                           fk = blk.first[3 * v + 2] - blk.lo[2];
        double wzr[3 * W], acc[3 * W];
        for (int c = 0; c < W; ++c)
          for (int d = 0; d < 3; ++d) {
            wzr[3 * c + d] = wz[c];
            acc[3 * c + d] = 0.0;
          }
        for (int a = 0; a < W; ++a) {
          for (int bb = 0; bb < W; ++bb) {
            const double wxy = wx[a] * wy[bb];
            const double* row = &ublock_[3 * (((fi + a) * blk.b[1] + fj + bb) * blk.b[2] + fk)];
#pragma omp simd
            for (int m = 0; m < 3 * W; ++m) acc[m] += (wxy * wzr[m]) * row[m];
          }
        }
        for (int d = 0; d < 3; ++d) {
          double u = 0.0;
          for (int c = 0; c < W; ++c) u += acc[3 * c + d];
          u_[3 * v + d] = u;
        }
        move_vertex(v, chk);
      });
      checks_[static_cast<std::size_t>(thread_num())] = chk;
    });
    VertexCheck all;
    for (const VertexCheck& c : checks_) {
      all.finite = all.finite && c.finite;
      all.in_gap = all.in_gap && c.in_gap;
    }
    return all;
  }

  // Visits every lattice node in the kernel support of every vertex (with repeats).
  template <class Visit>
  void for_each_support(const double* X, Visit&& visit) const {
    for (std::int64_t v = 0; v < nv_; ++v) {
      const ibm::Stencil st = ibm::make_stencil(grid_, kernel_, X + 3 * v);
      for (int a = 0; a < st.n; ++a)
        for (int b = 0; b < st.n; ++b)
          for (int c = 0; c < st.n; ++c) visit(ibm::node_index(grid_, st.i[a], st.j[b], st.k[c]));
    }
  }

  lattice::Lattice<T>& lat_;
  membrane::Membrane& mem_;
  std::int64_t nv_;
  std::vector<std::int32_t> tri_;
  std::vector<double> x_, x_spread_, f_, f_ext_, u_;
  std::vector<double> body_;
  bool body_lines_ = false;  // body_ is constant along z: the lattice's background lines
  Block cur_, prev_;             // this step's and the previous step's support blocks
  // The spreading's vertex ranges: a fixed count, so that the bits do not depend on the thread
  // count. More ranges let more threads spread at once but cost a copy of the block each in the
  // sum; with 2 and 4 ranges at 2 threads the spreading took 52-62 and 60-74 us at R = 8
  // (docs/performance.md), and the slab split they replace did not run faster on 2 threads
  // than on 1.
  static constexpr int kSpreadParts = 2;
  std::vector<double> fparts_;          // per range: spread forces on cur_ (zero between steps)
  std::vector<std::int32_t> rparts_;    // per range: row_lo then row_hi of its supports
  std::vector<double> ublock_;   // velocities on cur_
  std::vector<std::int64_t> box_;      // per thread: its vertices' support box (lo x y z, hi x y z)
  std::vector<VertexCheck> checks_;    // per thread: what its vertices' move found
  double factor_[2] = {1.0, 1.0};
  ibm::Kernel kernel_;
  ibm::Grid grid_;
  int classify_every_;
  std::vector<std::int64_t> inside_, previous_;
  std::int64_t steps_ = 0;
  bool have_spread_ = false;
  Overlap overlap_ = Overlap::Auto;
  int tune_block_ = 0, tune_steps_ = 0;  // Auto: the block being timed (kTuneBlocks: done)
  std::vector<double> tune_off_, tune_on_;  // Auto: the timed steps of each way
  TuneRecord last_tune_;
  std::int64_t since_tune_ = 0;
  bool auto_on_ = false;
  StepTimings timings_;
};

}  // namespace rbcflow::coupled
