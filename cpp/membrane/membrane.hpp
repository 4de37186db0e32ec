// Assembly of the membrane forces of one cell: per-triangle and per-edge kernel bodies write into
// per-element buffers, then a per-vertex gather sums them in a fixed order (ascending element
// index), so the result does not depend on the thread count or schedule.
#pragma once
#include <cstdint>
#include <vector>

#include "membrane/params.hpp"
#include "membrane/skalak.hpp"
#include "membrane/triangle_frame.hpp"
#include "membrane/viscosity.hpp"

namespace rbcflow::membrane {

struct Energies {
  double skalak, bending;
};

class Membrane {
 public:
  // reference (stress-free) positions nv*3, triangles nt*3 (int32), edges ne*2 and their
  // opposite vertices ne*2 (see bending.hpp for the orientation convention)
  Membrane(std::int64_t nv, const double* x_ref, std::int64_t nt, const std::int32_t* tri,
           std::int64_t ne, const std::int32_t* edges, const std::int32_t* edge_opposite,
           const Params& p);

  // elastic (Skalak) + bending forces at positions x, written (not added) into f (nv*3);
  // returns the energy. Not safe to call concurrently on one object (shared scratch buffers).
  double elastic_forces(const double* x, double* f) const;
  // Same, also returning the split energies.
  double elastic_forces(const double* x, double* f, Energies* e) const;
  Energies energies(const double* x) const;

  // SLS viscous forces ADDED into f; advances the per-triangle viscous state by dt (call once per
  // time step, after elastic_forces, with the same x). mu_s = mu_d = 0 adds nothing.
  void viscous_forces_step(const double* x, double dt, double* f);

  // One time step's forces: elastic (Skalak + bending) + SLS viscous (its state advanced by dt)
  // + f_add (nullable: the external load), written into f. The same physics as elastic_forces
  // then viscous_forces_step, in one triangle pass, one edge pass and one gather, in one
  // parallel region. The triangle's elastic and viscous dW/dG are summed before the vertex
  // forces, so the bits differ from the two-call path at rounding level. The triangle and edge
  // passes run as SIMD loops over blocks of elements staged in structure-of-arrays form.
  void step_forces(const double* x, double dt, const double* f_add, double* f);

  // viscous state for checkpoints: per triangle [E_prev(3: xx,xy,yy), T_dev(3), p] -> 7 doubles
  std::int64_t viscous_state_size() const { return nt_ * kViscousState; }
  void get_viscous_state(double* s) const;
  void set_viscous_state(const double* s);

  // A new time unit, r times the old one (a time acceleration changed by r, MODEL.md section 4;
  // the moduli come anew through set_params): the SLS tensions grow by r, and E_prev is moved so
  // that the next step's strain rate (E - E_prev) / dt is r times the last step's at the current
  // positions x (nv*3). The state then means in the new unit what it meant in the old one.
  void rescale_viscous_state(const double* x, double r);
  // New parameters (the same law and frame): the moduli of another time unit.
  void set_params(const Params& p);

  // per-triangle (I1, I2) at x (nt*2), signed dihedral angles per edge (ne)
  void strain_invariants(const double* x, double* out) const;
  void dihedral_angles(const double* x, double* theta) const;
  // Reference dihedral angles (ne): from x_ref by default; replaceable, e.g. theta0 = 0 for a
  // surface without spontaneous curvature.
  void get_theta0(double* theta0) const;
  void set_theta0(const double* theta0);

  std::int64_t nv() const { return nv_; }
  std::int64_t nt() const { return nt_; }
  std::int64_t ne() const { return ne_; }
  const Params& params() const { return p_; }

 private:
  void gather(const std::vector<double>& tri_buf, const std::vector<double>* edge_buf, double* f,
              bool add) const;

  // step_forces split over a team: thread t gathers the vertices [nv t / n, nv (t + 1) / n) and
  // computes every element that touches them, into buffers of its own (an element the split
  // cuts is computed on both sides, with the same bits). A thread then reads only data it wrote
  // itself: on a cell of a few thousand elements, fetching the cache lines another core wrote
  // costs more than computing the cut elements twice (docs/performance-log.md, "Work that stays on
  // its core: the membrane's and the spreading's splits"). A triangle's viscous state is advanced
  // in place by its first corner's thread; the other side of a cut triangle advances a copy of its
  // own (the same bits again), refreshed from visc_state_ whenever that was changed outside
  // step_forces.
  struct Share {
    std::int64_t v_begin = 0, v_end = 0;
    std::vector<std::int32_t> tris, edges;  // ascending element indices
    std::vector<double*> state_of;          // per listed triangle: its state (in place or copy)
    std::vector<std::int32_t> copied;       // the listed triangles whose state is a copy
    std::vector<double> copies;
    // its vertices' slots (CSR, in the order of vt_slot_ / ve_slot_) in tb and eb
    std::vector<std::int64_t> vt_start, vt_slot, ve_start, ve_slot;
    std::vector<double> tb, eb;
  };
  void build_shares(int team);
  void refresh_state_copies();
  std::vector<Share> shares_;
  bool copies_stale_ = true;

  std::int64_t nv_, nt_, ne_;
  Params p_;
  SkalakCoeffs sk_;
  std::vector<std::int32_t> tri_, edges_, opp_;
  std::vector<TriangleRef> ref_;
  std::vector<double> theta0_;
  std::vector<double> visc_state_;
  // vertex -> slots in the element buffers (CSR), ascending element index
  std::vector<std::int64_t> vt_start_, vt_slot_, ve_start_, ve_slot_;
  mutable std::vector<double> tri_buf_, edge_buf_, tri_energy_, edge_energy_;
};

}  // namespace rbcflow::membrane
