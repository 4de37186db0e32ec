// Bindings of the coupled time loop: thin, no logic.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/vector.h>

#include <cstdint>
#include <initializer_list>
#include <utility>
#include <vector>

#include "coupled/coupled_solver.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using VecView = nb::ndarray<double, nb::numpy, nb::shape<-1, 3>, nb::c_contig>;
using VecIn = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using TriIn = nb::ndarray<const std::int32_t, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using FieldIn = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using IndexIn = nb::ndarray<const std::int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

nb::dict dict_of(std::initializer_list<std::pair<const char*, double>> items) {
  nb::dict d;
  for (const auto& [key, value] : items) d[key] = value;
  return d;
}

template <class T>
void bind_solver(nb::module_& m, const char* name) {
  using S = rbcflow::coupled::CoupledSolver<T>;
  nb::class_<S>(m, name)
      .def(
          "__init__",
          [](S* self, rbcflow::lattice::Lattice<T>& lat, rbcflow::membrane::Membrane& mem,
             TriIn tri, VecIn x0, int kernel, bool walls_z, int classify_every) {
            new (self) S(lat, mem, std::int64_t(tri.shape(0)), tri.data(), x0.data(),
                         static_cast<rbcflow::ibm::Kernel>(kernel), walls_z, classify_every);
          },
          "lattice"_a, "membrane"_a, "triangles"_a, "positions"_a, "kernel"_a, "walls_z"_a,
          "classify_every"_a, nb::keep_alive<1, 2>(), nb::keep_alive<1, 3>())
      .def_prop_ro(
          "positions",
          [](S& s) { return VecView(s.positions(), {size_t(s.nv()), 3}, nb::find(&s)); },
          nb::rv_policy::reference_internal)
      .def_prop_ro(
          "external_forces",
          [](S& s) { return VecView(s.external_forces(), {size_t(s.nv()), 3}, nb::find(&s)); },
          nb::rv_policy::reference_internal)
      .def_prop_ro("vertex_forces",
                   [](S& s) {
                     return VecView(const_cast<double*>(s.vertex_forces()), {size_t(s.nv()), 3},
                                    nb::find(&s));
                   },
                   nb::rv_policy::reference_internal)
      .def_prop_ro("vertex_velocities",
                   [](S& s) {
                     return VecView(const_cast<double*>(s.vertex_velocities()),
                                    {size_t(s.nv()), 3}, nb::find(&s));
                   },
                   nb::rv_policy::reference_internal)
      .def_prop_ro("steps", &S::steps)
      .def_prop_ro("inside_nodes", [](S& s) { return s.inside_nodes(); })
      .def(
          "set_body_force",
          [](S& s, FieldIn body, double f_out, double f_in) {
            s.set_body_force(std::vector<double>(body.data(), body.data() + body.size()), f_out,
                             f_in);
          },
          "body"_a, "factor_outside"_a, "factor_inside"_a)
      .def("clear_body_force", [](S& s) { s.set_body_force({}, 1.0, 1.0); })
      .def("classify", &S::classify)
      .def("timings",
           [](const S& s) {
             const auto& t = s.timings();
             nb::dict d = dict_of({{"fluid_s", t.fluid},
                                   {"membrane_s", t.membrane},
                                   {"spread_s", t.spread},
                                   {"interpolate_s", t.interpolate},
                                   {"classify_s", t.classify},
                                   {"step_s", t.step}});
             d["steps"] = t.steps;
             d["overlapped_steps"] = t.overlapped_steps;
             return d;
           })
      .def("reset_timings", &S::reset_timings)
      .def_prop_rw(
          "overlap_mode", [](const S& s) { return static_cast<int>(s.overlap()); },
          [](S& s, int mode) {
            if (mode < 0 || mode > 2) throw nb::value_error("overlap_mode must be 0, 1 or 2");
            s.set_overlap(static_cast<rbcflow::coupled::Overlap>(mode));
          },
          "0 off, 1 on, 2 auto (the default): overlap the membrane and the spreading with the "
          "fluid; the same bits either way.")
      .def_prop_ro("overlap_chosen", &S::overlap_chosen)
      .def_prop_ro(
          "last_tune",
          [](const S& s) {
            const auto& r = s.last_tune();
            return dict_of({{"mean_on_s", r.mean_on},
                            {"mean_off_s", r.mean_off},
                            {"median_on_s", r.median_on},
                            {"median_off_s", r.median_off}});
          },
          "Auto's last timing of both ways, seconds per step (zeros before the first).")
      .def_prop_ro("support_block_nodes", &S::support_block_nodes)
      .def(
          "restore",
          [](S& s, std::int64_t steps, IndexIn inside) {
            s.restore(steps, std::vector<std::int64_t>(inside.data(), inside.data() + inside.size()));
          },
          "steps"_a, "inside_nodes"_a)
      .def(
          "run",
          [](S& s, std::int64_t n) {
            rbcflow::coupled::RunStatus st;
            {
              nb::gil_scoped_release release;
              st = s.run(n);
            }
            return nb::make_tuple(st.steps_done, st.code, st.max_mach);
          },
          "n"_a, "Run n coupled steps; returns (steps_done, code, max_mach).");
}

}  // namespace

void bind_coupled(nb::module_& m) {
  bind_solver<double>(m, "CoupledSolver64");
  bind_solver<float>(m, "CoupledSolver32");
  m.attr("STOP_CODES") = nb::make_tuple("ok", "fluid NaN", "fluid Mach > 0.3", "vertex NaN",
                                        "vertex left the wall gap");
}
