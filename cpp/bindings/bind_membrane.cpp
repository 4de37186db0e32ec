// Thin bindings of cpp/membrane: the Python side allocates every output array.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <stdexcept>

#include "membrane/membrane.hpp"

namespace nb = nanobind;
namespace mb = rbcflow::membrane;
using CD = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using CI = nb::ndarray<const std::int32_t, nb::c_contig, nb::device::cpu>;
using D = nb::ndarray<double, nb::c_contig, nb::device::cpu>;

namespace {
void need(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(what);
}
}  // namespace

void bind_membrane(nb::module_& m) {
  nb::enum_<mb::SkalakForm>(m, "SkalakForm")
      .value("Paper", mb::SkalakForm::Paper)
      .value("BarthesBiesel", mb::SkalakForm::BarthesBiesel)
      .value("NeoHookean", mb::SkalakForm::NeoHookean);
  nb::enum_<mb::ViscosityFrame>(m, "ViscosityFrame")
      .value("Reference", mb::ViscosityFrame::Reference)
      .value("Current", mb::ViscosityFrame::Current);

  nb::class_<mb::Params>(m, "Params")
      .def(nb::init<>())
      .def_rw("kS", &mb::Params::kS)
      .def_rw("kalpha", &mb::Params::kalpha)
      .def_rw("kB", &mb::Params::kB)
      .def_rw("mu_s", &mb::Params::mu_s)
      .def_rw("mu_d", &mb::Params::mu_d)
      .def_rw("k_prime", &mb::Params::k_prime)
      .def_rw("form", &mb::Params::form)
      .def_rw("frame", &mb::Params::frame);

  nb::class_<mb::Membrane>(m, "Membrane")
      .def(
          "__init__",
          [](mb::Membrane* self, CD x_ref, CI tri, CI edges, CI opp, const mb::Params& p) {
            need(x_ref.size() % 3 == 0 && tri.size() % 3 == 0 && edges.size() % 2 == 0 &&
                     opp.size() == edges.size(),
                 "Membrane: bad array sizes");
            new (self) mb::Membrane(static_cast<std::int64_t>(x_ref.size() / 3), x_ref.data(),
                                    static_cast<std::int64_t>(tri.size() / 3), tri.data(),
                                    static_cast<std::int64_t>(edges.size() / 2), edges.data(),
                                    opp.data(), p);
          },
          nb::arg("x_ref"), nb::arg("triangles"), nb::arg("edges"), nb::arg("edge_opposite"),
          nb::arg("params"))
      .def(
          "elastic_forces",
          [](const mb::Membrane& self, CD x, D f) {
            need(x.size() == 3 * static_cast<std::size_t>(self.nv()) && f.size() == x.size(),
                 "elastic_forces: x and f must hold nv*3 doubles");
            mb::Energies e{};
            self.elastic_forces(x.data(), f.data(), &e);
            return nb::make_tuple(e.skalak, e.bending);
          },
          nb::arg("x"), nb::arg("f"),
          "Skalak + bending forces written into f; returns (W_skalak, W_bending).")
      .def(
          "viscous_forces_step",
          [](mb::Membrane& self, CD x, double dt, D f) {
            need(x.size() == 3 * static_cast<std::size_t>(self.nv()) && f.size() == x.size(),
                 "viscous_forces_step: x and f must hold nv*3 doubles");
            self.viscous_forces_step(x.data(), dt, f.data());
          },
          nb::arg("x"), nb::arg("dt"), nb::arg("f"))
      .def(
          "step_forces",
          [](mb::Membrane& self, CD x, double dt, CD f_add, D f) {
            need(x.size() == 3 * static_cast<std::size_t>(self.nv()) && f.size() == x.size() &&
                     f_add.size() == x.size(),
                 "step_forces: x, f_add and f must hold nv*3 doubles");
            self.step_forces(x.data(), dt, f_add.data(), f.data());
          },
          nb::arg("x"), nb::arg("dt"), nb::arg("f_add"), nb::arg("f"),
          "One coupled step's membrane forces (elastic + viscous + f_add) written into f.")
      .def("viscous_state_size", &mb::Membrane::viscous_state_size)
      .def(
          "get_viscous_state",
          [](const mb::Membrane& self, D s) {
            need(s.size() == static_cast<std::size_t>(self.viscous_state_size()), "state size");
            self.get_viscous_state(s.data());
          },
          nb::arg("out"))
      .def(
          "set_viscous_state",
          [](mb::Membrane& self, CD s) {
            need(s.size() == static_cast<std::size_t>(self.viscous_state_size()), "state size");
            self.set_viscous_state(s.data());
          },
          nb::arg("state"))
      .def(
          "rescale_viscous_state",
          [](mb::Membrane& self, CD x, double r) {
            need(x.size() == 3 * static_cast<std::size_t>(self.nv()), "x must hold nv*3 doubles");
            self.rescale_viscous_state(x.data(), r);
          },
          nb::arg("x"), nb::arg("r"),
          "The SLS state into a time unit r times the old one (a time acceleration x r).")
      .def("set_params", &mb::Membrane::set_params, nb::arg("params"),
           "New moduli and viscosities (the law and the frame as built).")
      .def(
          "strain_invariants",
          [](const mb::Membrane& self, CD x, D out) {
            need(x.size() == 3 * static_cast<std::size_t>(self.nv()) &&
                     out.size() == 2 * static_cast<std::size_t>(self.nt()),
                 "strain_invariants: sizes");
            self.strain_invariants(x.data(), out.data());
          },
          nb::arg("x"), nb::arg("out"))
      .def(
          "dihedral_angles",
          [](const mb::Membrane& self, CD x, D out) {
            need(x.size() == 3 * static_cast<std::size_t>(self.nv()) &&
                     out.size() == static_cast<std::size_t>(self.ne()),
                 "dihedral_angles: sizes");
            self.dihedral_angles(x.data(), out.data());
          },
          nb::arg("x"), nb::arg("out"))
      .def(
          "get_theta0",
          [](const mb::Membrane& self, D out) {
            need(out.size() == static_cast<std::size_t>(self.ne()), "theta0 size");
            self.get_theta0(out.data());
          },
          nb::arg("out"))
      .def(
          "set_theta0",
          [](mb::Membrane& self, CD t) {
            need(t.size() == static_cast<std::size_t>(self.ne()), "theta0 size");
            self.set_theta0(t.data());
          },
          nb::arg("theta0"))
      .def("nv", &mb::Membrane::nv)
      .def("nt", &mb::Membrane::nt)
      .def("ne", &mb::Membrane::ne);
}
