#include "membrane/membrane.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "common/launch.hpp"
#include "membrane/bending.hpp"

namespace rbcflow::membrane {

namespace {
void build_csr(std::int64_t nv, std::int64_t nelem, int per, const std::int32_t* const* idx_of,
               std::vector<std::int64_t>& start, std::vector<std::int64_t>& slot) {
  start.assign(nv + 1, 0);
  for (std::int64_t e = 0; e < nelem; ++e)
    for (int k = 0; k < per; ++k) ++start[idx_of[e][k] + 1];
  for (std::int64_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  slot.assign(start[nv], 0);
  std::vector<std::int64_t> fill(start.begin(), start.end() - 1);
  for (std::int64_t e = 0; e < nelem; ++e)
    for (int k = 0; k < per; ++k) slot[fill[idx_of[e][k]]++] = e * per + k;
}
}  // namespace

Membrane::Membrane(std::int64_t nv, const double* x_ref, std::int64_t nt, const std::int32_t* tri,
                   std::int64_t ne, const std::int32_t* edges, const std::int32_t* edge_opposite,
                   const Params& p)
    : nv_(nv), nt_(nt), ne_(ne), p_(p), sk_(skalak_coeffs(p.form, p.kS, p.kalpha)),
      tri_(tri, tri + 3 * nt), edges_(edges, edges + 2 * ne), opp_(edge_opposite, edge_opposite + 2 * ne) {
  if (nv <= 0 || nt <= 0 || ne < 0) throw std::invalid_argument("Membrane: empty mesh");
  for (auto i : tri_)
    if (i < 0 || i >= nv) throw std::invalid_argument("Membrane: triangle vertex out of range");
  for (std::int64_t k = 0; k < 2 * ne; ++k)
    if (edges_[k] < 0 || edges_[k] >= nv || opp_[k] < 0 || opp_[k] >= nv)
      throw std::invalid_argument("Membrane: edge vertex out of range");
  ref_.resize(nt);
  for (std::int64_t t = 0; t < nt; ++t)
    ref_[t] = triangle_reference(x_ref + 3 * tri_[3 * t], x_ref + 3 * tri_[3 * t + 1],
                                 x_ref + 3 * tri_[3 * t + 2]);
  theta0_.resize(ne);
  for (std::int64_t e = 0; e < ne; ++e)
    theta0_[e] = dihedral_angle(x_ref, edges_[2 * e], edges_[2 * e + 1], opp_[2 * e],
                                opp_[2 * e + 1], nullptr);
  visc_state_.assign(nt * kViscousState, 0.0);

  std::vector<const std::int32_t*> tp(nt), ep(ne);
  std::vector<std::int32_t> quad(4 * ne);
  for (std::int64_t t = 0; t < nt; ++t) tp[t] = &tri_[3 * t];
  for (std::int64_t e = 0; e < ne; ++e) {
    quad[4 * e] = edges_[2 * e];
    quad[4 * e + 1] = edges_[2 * e + 1];
    quad[4 * e + 2] = opp_[2 * e];
    quad[4 * e + 3] = opp_[2 * e + 1];
    ep[e] = &quad[4 * e];
  }
  build_csr(nv, nt, 3, tp.data(), vt_start_, vt_slot_);
  build_csr(nv, ne, 4, ep.data(), ve_start_, ve_slot_);
  tri_buf_.assign(nt * 9, 0.0);
  edge_buf_.assign(ne * 12, 0.0);
  tri_energy_.assign(nt, 0.0);
  edge_energy_.assign(ne, 0.0);
}

namespace {
// Kernel body of the gather for vertex v: its slots of the triangle buffer (3 doubles each), then
// of the edge buffer, in ascending element order; plus add[v] (nullable) or the old f[v].
inline void gather_vertex(index_t v, const double* tb, const std::int64_t* vts,
                          const std::int64_t* vtl, const double* eb, const std::int64_t* ves,
                          const std::int64_t* vel, const double* add, bool accumulate, double* f) {
  double s[3] = {0.0, 0.0, 0.0};
  for (std::int64_t k = vts[v]; k < vts[v + 1]; ++k)
    for (int c = 0; c < 3; ++c) s[c] += tb[3 * vtl[k] + c];
  if (eb)
    for (std::int64_t k = ves[v]; k < ves[v + 1]; ++k)
      for (int c = 0; c < 3; ++c) s[c] += eb[3 * vel[k] + c];
  if (add)
    for (int c = 0; c < 3; ++c) s[c] += add[3 * v + c];
  for (int c = 0; c < 3; ++c) f[3 * v + c] = accumulate ? f[3 * v + c] + s[c] : s[c];
}
}  // namespace

void Membrane::gather(const std::vector<double>& tri_buf, const std::vector<double>* edge_buf,
                      double* f, bool add) const {
  const double* tb = tri_buf.data();
  const double* eb = edge_buf ? edge_buf->data() : nullptr;
  const std::int64_t* vts = vt_start_.data();
  const std::int64_t* vtl = vt_slot_.data();
  const std::int64_t* ves = ve_start_.data();
  const std::int64_t* vel = ve_slot_.data();
  launch(nv_, [=](index_t v) { gather_vertex(v, tb, vts, vtl, eb, ves, vel, nullptr, add, f); });
}

namespace {
// Elements per SIMD block of step_forces: the block's staged inputs and outputs (up to 44
// doubles per element) stay in L1.
constexpr int kBlock = 64;
using Lanes = double[kBlock];

// Staging copies between the elements' gathered data and a block's lanes: scalar on purpose
// (vectorised, the gathered loads are gather instructions, microcoded on this machine).
#if defined(__GNUC__) && !defined(__clang__)
#define RBCFLOW_SCALAR __attribute__((optimize("no-tree-vectorize")))
#else
#define RBCFLOW_SCALAR
#endif

RBCFLOW_SCALAR void stage_triangles(const std::int32_t* list, int m, const std::int32_t* tri,
                                    const double* x, const TriangleRef* ref,
                                    double* const* state_of, bool viscous, Lanes* X, Lanes* R,
                                    Lanes* V) {
  for (int l = 0; l < m; ++l) {
    const std::int64_t t = list[l];
    const std::int32_t* tv = tri + 3 * t;
    for (int corner = 0; corner < 3; ++corner)
      for (int c = 0; c < 3; ++c) X[3 * corner + c][l] = x[3 * tv[corner] + c];
    const TriangleRef& r = ref[t];
    R[0][l] = r.inv00;
    R[1][l] = r.inv01;
    R[2][l] = r.inv11;
    R[3][l] = r.area0;
    if (viscous)
      for (int k = 0; k < kViscousState; ++k) V[k][l] = state_of[l][k];
  }
}

RBCFLOW_SCALAR void unstage_state(double* const* state_of, int m, const Lanes* V) {
  for (int l = 0; l < m; ++l)
    for (int k = 0; k < kViscousState; ++k) state_of[l][k] = V[k][l];
}

RBCFLOW_SCALAR void unstage(std::int64_t b0, int m, int per, const Lanes* F, double* out) {
  for (int l = 0; l < m; ++l)
    for (int k = 0; k < per; ++k) out[per * (b0 + l) + k] = F[k][l];
}

RBCFLOW_SCALAR void stage_edges(const std::int32_t* list, int m, const std::int32_t* ed,
                                const std::int32_t* op, const double* x, const double* th0,
                                Lanes* X, double* T0) {
  for (int l = 0; l < m; ++l) {
    const std::int64_t e = list[l];
    const std::int32_t v4[4] = {ed[2 * e], ed[2 * e + 1], op[2 * e], op[2 * e + 1]};
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 3; ++c) X[3 * a + c][l] = x[3 * v4[a] + c];
    T0[l] = th0[e];
  }
}

// The triangle body (skalak_triangle + sls_triangle of the scalar path, with the elastic and
// viscous stresses summed) over the block's lanes. Plain loop, no omp simd: GCC 12's simd
// lowering turns the body's small local arrays into per-lane arrays indexed by a loop
// variable, which it then refuses as scatters; the auto-vectoriser scalarises them first.
// The flags are template parameters so that no select on a loop-invariant flag is left.
template <bool Viscous, int Neo, int MuS, int MuD, bool Current = false>
void triangle_lanes(int m, const Lanes* __restrict X, const Lanes* __restrict R,
                    Lanes* __restrict V, Lanes* __restrict F, const SkalakCoeffs& sk_in,
                    const ViscousCoeffs& vc_in, double dt) {
  const SkalakCoeffs sk = sk_in;  // locals: loads the stores cannot alias
  const ViscousCoeffs vc = vc_in;
  for (int l = 0; l < m; ++l) {
    const double inv00 = R[0][l], inv01 = R[1][l], inv11 = R[2][l], area0 = R[3][l];
    double f0[3], f1[3], g[3], S[3], f9[9];
    for (int c = 0; c < 3; ++c) {  // deformation_gradient on the staged coordinates
      const double u1 = X[3 + c][l] - X[c][l];
      const double u2 = X[6 + c][l] - X[c][l];
      f0[c] = u1 * inv00;
      f1[c] = u1 * inv01 + u2 * inv11;
    }
    cauchy_green(f0, f1, g);
    skalak_stress<Neo>(g, area0, sk, S, nullptr);
    if constexpr (Viscous) {
      double sv[kViscousState];
      for (int k = 0; k < kViscousState; ++k) sv[k] = V[k][l];
      if constexpr (Current)
        sls_current_stress_step<MuS, MuD>(g, area0, vc, dt, sv, S);
      else
        sls_stress_step<MuS, MuD>(g, area0, vc, dt, sv, S);
      for (int k = 0; k < kViscousState; ++k) V[k][l] = sv[k];
    }
    forces_from_dWdG(f0, f1, S, inv00, inv01, inv11, f9);
    for (int k = 0; k < 9; ++k) F[k][l] = f9[k];
  }
}

using TriangleLanes = void (*)(int, const Lanes*, const Lanes*, Lanes*, Lanes*,
                               const SkalakCoeffs&, const ViscousCoeffs&, double);
template <bool Current>
TriangleLanes viscous_lanes_for(bool neo, bool mu_s, bool mu_d) {
  const int key = 4 * neo + 2 * mu_s + mu_d;
  switch (key) {
    case 0: return triangle_lanes<true, 0, 0, 0, Current>;
    case 1: return triangle_lanes<true, 0, 0, 1, Current>;
    case 2: return triangle_lanes<true, 0, 1, 0, Current>;
    case 3: return triangle_lanes<true, 0, 1, 1, Current>;
    case 4: return triangle_lanes<true, 1, 0, 0, Current>;
    case 5: return triangle_lanes<true, 1, 0, 1, Current>;
    case 6: return triangle_lanes<true, 1, 1, 0, Current>;
    default: return triangle_lanes<true, 1, 1, 1, Current>;
  }
}

TriangleLanes triangle_lanes_for(bool viscous, bool neo, bool mu_s, bool mu_d, bool current) {
  if (!viscous) return neo ? triangle_lanes<false, 1, 0, 0> : triangle_lanes<false, 0, 0, 0>;
  return current ? viscous_lanes_for<true>(neo, mu_s, mu_d)
                 : viscous_lanes_for<false>(neo, mu_s, mu_d);
}

void edge_lanes(int m, const Lanes* __restrict X, const double* __restrict T0,
                Lanes* __restrict F, double kB) {
  for (int l = 0; l < m; ++l) {
    double xa[3], xb[3], xc[3], xd[3], f12[12];
    for (int c = 0; c < 3; ++c) {
      xa[c] = X[c][l];
      xb[c] = X[3 + c][l];
      xc[c] = X[6 + c][l];
      xd[c] = X[9 + c][l];
    }
    bending_edge_at(xa, xb, xc, xd, T0[l], kB, f12, nullptr);
    for (int k = 0; k < 12; ++k) F[k][l] = f12[k];
  }
}
}  // namespace

void Membrane::step_forces(const double* x, double dt, const double* f_add, double* f) {
  const std::int32_t* tri = tri_.data();
  const TriangleRef* ref = ref_.data();
  const SkalakCoeffs sk = sk_;
  const bool viscous = p_.mu_s > 0.0 || p_.mu_d > 0.0;
  const ViscousCoeffs vc{p_.k_prime, p_.mu_s, p_.mu_d};
  const std::int32_t* ed = edges_.data();
  const std::int32_t* op = opp_.data();
  const double* th0 = theta0_.data();
  const double kB = p_.kB;
  const TriangleLanes lanes = triangle_lanes_for(viscous, sk.neo_hookean, vc.mu_s > 0.0,
                                                 vc.mu_d > 0.0,
                                                 p_.frame == ViscosityFrame::Current);
  // The triangle and edge bodies are scalar code of about a hundred flops on gathered vertices:
  // each thread stages a block of elements' inputs in structure-of-arrays form, runs the bodies
  // over the block as one SIMD loop, and copies the results back to the element buffers (the
  // thread's own, see Share).
  parallel_region([&] {
#pragma omp single
    {
      if (static_cast<int>(shares_.size()) != team_size()) build_shares(team_size());
      if (copies_stale_) refresh_state_copies();
    }  // (the single's barrier: every thread sees the shares)
    Share& sh = shares_[static_cast<std::size_t>(thread_num())];
    alignas(64) Lanes X[12], R[4], V[kViscousState], F[12];
    alignas(64) double T0[kBlock];
    const std::int64_t ntl = static_cast<std::int64_t>(sh.tris.size());
    for (std::int64_t b0 = 0; b0 < ntl; b0 += kBlock) {
      const int m = static_cast<int>(std::min<std::int64_t>(kBlock, ntl - b0));
      const std::int32_t* list = sh.tris.data() + b0;
      double* const* state_of = sh.state_of.data() + b0;
      stage_triangles(list, m, tri, x, ref, state_of, viscous, X, R, V);
      lanes(m, X, R, V, F, sk, vc, dt);
      if (viscous) unstage_state(state_of, m, V);
      unstage(b0, m, 9, F, sh.tb.data());
    }
    const std::int64_t nel = static_cast<std::int64_t>(sh.edges.size());
    for (std::int64_t b0 = 0; b0 < nel; b0 += kBlock) {
      const int m = static_cast<int>(std::min<std::int64_t>(kBlock, nel - b0));
      stage_edges(sh.edges.data() + b0, m, ed, op, x, th0, X, T0);
      edge_lanes(m, X, T0, F, kB);
      unstage(b0, m, 12, F, sh.eb.data());
    }
    // no barrier: the gather reads only this thread's buffers
    const std::int64_t* vts = sh.vt_start.data();
    const std::int64_t* vtl = sh.vt_slot.data();
    const std::int64_t* ves = sh.ve_start.data();
    const std::int64_t* vel = sh.ve_slot.data();
    const double* tb = sh.tb.data();
    const double* eb = sh.eb.data();
    for (std::int64_t v = sh.v_begin; v < sh.v_end; ++v) {
      const std::int64_t lv = v - sh.v_begin;
      double s[3] = {0.0, 0.0, 0.0};  // the order of gather_vertex: triangles, edges, f_add
      for (std::int64_t k = vts[lv]; k < vts[lv + 1]; ++k)
        for (int c = 0; c < 3; ++c) s[c] += tb[3 * vtl[k] + c];
      for (std::int64_t k = ves[lv]; k < ves[lv + 1]; ++k)
        for (int c = 0; c < 3; ++c) s[c] += eb[3 * vel[k] + c];
      if (f_add)
        for (int c = 0; c < 3; ++c) s[c] += f_add[3 * v + c];
      for (int c = 0; c < 3; ++c) f[3 * v + c] = s[c];
    }
  });
}

void Membrane::refresh_state_copies() {
  for (Share& sh : shares_)
    for (std::size_t g = 0; g < sh.copied.size(); ++g)
      for (int k = 0; k < kViscousState; ++k)
        sh.copies[kViscousState * g + k] = visc_state_[kViscousState * sh.copied[g] + k];
  copies_stale_ = false;
}

void Membrane::build_shares(int team) {
  shares_.assign(static_cast<std::size_t>(team), Share{});
  copies_stale_ = true;
  std::vector<std::int64_t> pos_t(static_cast<std::size_t>(nt_)), pos_e(static_cast<std::size_t>(ne_));
  for (int t = 0; t < team; ++t) {
    Share& sh = shares_[static_cast<std::size_t>(t)];
    sh.v_begin = nv_ * t / team;
    sh.v_end = nv_ * (t + 1) / team;
    auto mine = [&](std::int32_t v) { return v >= sh.v_begin && v < sh.v_end; };
    for (std::int64_t e = 0; e < nt_; ++e) {
      const std::int32_t* tv = &tri_[static_cast<std::size_t>(3 * e)];
      pos_t[e] = -1;
      if (mine(tv[0]) || mine(tv[1]) || mine(tv[2])) {
        pos_t[e] = static_cast<std::int64_t>(sh.tris.size());
        sh.tris.push_back(static_cast<std::int32_t>(e));
        if (!mine(tv[0])) sh.copied.push_back(static_cast<std::int32_t>(e));
      }
    }
    sh.copies.assign(kViscousState * sh.copied.size(), 0.0);
    for (std::size_t l = 0, g = 0; l < sh.tris.size(); ++l) {
      const std::int64_t e = sh.tris[l];
      if (mine(tri_[static_cast<std::size_t>(3 * e)]))
        sh.state_of.push_back(visc_state_.data() + kViscousState * e);
      else
        sh.state_of.push_back(sh.copies.data() + kViscousState * g++);
    }
    for (std::int64_t e = 0; e < ne_; ++e) {
      pos_e[e] = -1;
      if (mine(edges_[2 * e]) || mine(edges_[2 * e + 1]) || mine(opp_[2 * e]) ||
          mine(opp_[2 * e + 1])) {
        pos_e[e] = static_cast<std::int64_t>(sh.edges.size());
        sh.edges.push_back(static_cast<std::int32_t>(e));
      }
    }
    const std::int64_t nvl = sh.v_end - sh.v_begin;
    sh.vt_start.assign(static_cast<std::size_t>(nvl + 1), 0);
    sh.ve_start.assign(static_cast<std::size_t>(nvl + 1), 0);
    for (std::int64_t v = sh.v_begin; v < sh.v_end; ++v) {
      for (std::int64_t k = vt_start_[v]; k < vt_start_[v + 1]; ++k)
        sh.vt_slot.push_back(3 * pos_t[vt_slot_[k] / 3] + vt_slot_[k] % 3);
      for (std::int64_t k = ve_start_[v]; k < ve_start_[v + 1]; ++k)
        sh.ve_slot.push_back(4 * pos_e[ve_slot_[k] / 4] + ve_slot_[k] % 4);
      sh.vt_start[v - sh.v_begin + 1] = static_cast<std::int64_t>(sh.vt_slot.size());
      sh.ve_start[v - sh.v_begin + 1] = static_cast<std::int64_t>(sh.ve_slot.size());
    }
    sh.tb.assign(9 * sh.tris.size(), 0.0);
    sh.eb.assign(12 * sh.edges.size(), 0.0);
  }
}

double Membrane::elastic_forces(const double* x, double* f) const {
  return elastic_forces(x, f, nullptr);
}

double Membrane::elastic_forces(const double* x, double* f, Energies* en) const {
  const std::int32_t* tri = tri_.data();
  const TriangleRef* ref = ref_.data();
  const SkalakCoeffs sk = sk_;
  double* tb = tri_buf_.data();
  double* te = tri_energy_.data();
  launch(nt_, [=](index_t t) {
    te[t] = skalak_triangle(x, tri + 3 * t, ref[t], sk, tb + 9 * t, nullptr);
  });
  const std::int32_t* ed = edges_.data();
  const std::int32_t* op = opp_.data();
  const double* th0 = theta0_.data();
  const double kB = p_.kB;
  double* eb = edge_buf_.data();
  double* ee = edge_energy_.data();
  launch(ne_, [=](index_t e) {
    ee[e] = bending_edge(x, ed + 2 * e, op + 2 * e, th0[e], kB, eb + 12 * e, nullptr);
  });
  gather(tri_buf_, &edge_buf_, f, false);
  double ws = 0.0, wb = 0.0;  // fixed-order sums
  for (std::int64_t t = 0; t < nt_; ++t) ws += te[t];
  for (std::int64_t e = 0; e < ne_; ++e) wb += ee[e];
  if (en) *en = {ws, wb};
  return ws + wb;
}

Energies Membrane::energies(const double* x) const {
  std::vector<double> f(3 * nv_);
  Energies e{};
  elastic_forces(x, f.data(), &e);
  return e;
}

void Membrane::viscous_forces_step(const double* x, double dt, double* f) {
  if (p_.mu_s <= 0.0 && p_.mu_d <= 0.0) return;
  const std::int32_t* tri = tri_.data();
  const TriangleRef* ref = ref_.data();
  const ViscousCoeffs vc{p_.k_prime, p_.mu_s, p_.mu_d};
  const ViscosityFrame frame = p_.frame;
  double* st = visc_state_.data();
  double* tb = tri_buf_.data();
  launch(nt_, [=](index_t t) {
    sls_triangle(x, tri + 3 * t, ref[t], vc, frame, dt, st + kViscousState * t, tb + 9 * t);
  });
  copies_stale_ = true;
  gather(tri_buf_, nullptr, f, true);
}

void Membrane::get_viscous_state(double* s) const {
  for (std::size_t k = 0; k < visc_state_.size(); ++k) s[k] = visc_state_[k];
}
void Membrane::set_viscous_state(const double* s) {
  for (std::size_t k = 0; k < visc_state_.size(); ++k) visc_state_[k] = s[k];
  copies_stale_ = true;
}

void Membrane::set_params(const Params& p) {
  if (p.form != p_.form || p.frame != p_.frame)
    throw std::invalid_argument("set_params: the elastic law and the viscous frame stay as built");
  p_ = p;
  sk_ = skalak_coeffs(p_.form, p_.kS, p_.kalpha);
}

void Membrane::rescale_viscous_state(const double* x, double r) {
  if (!(r > 0.0) || !std::isfinite(r))
    throw std::invalid_argument("rescale_viscous_state: the ratio must be positive and finite");
  const std::int32_t* tri = tri_.data();
  const TriangleRef* ref = ref_.data();
  double* st = visc_state_.data();
  launch(nt_, [=](index_t t) {
    const std::int32_t* v = tri + 3 * t;
    double f0[3], f1[3], g[3], E[3];
    deformation_gradient(x, v[0], v[1], v[2], ref[t], f0, f1);
    cauchy_green(f0, f1, g);
    green_strain(g, E);
    double* s = st + kViscousState * t;
    for (int c = 0; c < 3; ++c) s[c] = E[c] - r * (E[c] - s[c]);
    for (int c = 3; c < kViscousState; ++c) s[c] *= r;
  });
  copies_stale_ = true;
}

void Membrane::strain_invariants(const double* x, double* out) const {
  const std::int32_t* tri = tri_.data();
  const TriangleRef* ref = ref_.data();
  const SkalakCoeffs sk = sk_;
  double* tb = tri_buf_.data();
  launch(nt_, [=](index_t t) { skalak_triangle(x, tri + 3 * t, ref[t], sk, tb + 9 * t, out + 2 * t); });
}

void Membrane::dihedral_angles(const double* x, double* theta) const {
  const std::int32_t* ed = edges_.data();
  const std::int32_t* op = opp_.data();
  launch(ne_, [=](index_t e) {
    theta[e] = dihedral_angle(x, ed[2 * e], ed[2 * e + 1], op[2 * e], op[2 * e + 1], nullptr);
  });
}

void Membrane::get_theta0(double* theta0) const {
  for (std::int64_t e = 0; e < ne_; ++e) theta0[e] = theta0_[e];
}
void Membrane::set_theta0(const double* theta0) {
  for (std::int64_t e = 0; e < ne_; ++e) theta0_[e] = theta0[e];
}

}  // namespace rbcflow::membrane
