// Thin bindings of rbcflow::lattice: Lattice64 / Lattice32, the bandwidth kernel and the
// collision kernel alone.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <stdexcept>

#include "lattice/bandwidth.hpp"
#include "lattice/collision_rate.hpp"
#include "lattice/lattice.hpp"

namespace nb = nanobind;
using rbcflow::lattice::Collision;
using rbcflow::lattice::Lattice;
using rbcflow::lattice::StepStatus;

namespace {

using Arr = nb::ndarray<double, nb::c_contig, nb::device::cpu>;
using ArrIn = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;

template <class A>

void check_size(const A& a, std::int64_t n, const char* what) {
  if (static_cast<std::int64_t>(a.size()) != n)
    throw std::invalid_argument(std::string(what) + ": wrong number of elements");
}

template <class T>
void bind_one(nb::module_& m, const char* name) {
  using L = Lattice<T>;
  nb::class_<L>(m, name)
      // The constructor touches every page of the populations (gigabytes on a large lattice,
      // seconds to tens of seconds): without the GIL, so that the run's set-up can still answer
      // SIGINT/SIGTERM meanwhile (rbcflow.runner.RunSignals).
      .def(nb::init<int, int, int, Collision, double>(), nb::arg("nx"), nb::arg("ny"),
           nb::arg("nz"), nb::arg("collision"), nb::arg("magic") = 3.0 / 16.0,
           nb::call_guard<nb::gil_scoped_release>())
      .def_prop_ro("nx", &L::nx)
      .def_prop_ro("ny", &L::ny)
      .def_prop_ro("nz", &L::nz)
      .def_prop_ro("time_step", &L::time_step)
      .def_prop_ro("parallel_step", &L::parallel_step,
                   "whether run() uses the team of threads (below its size a step is serial)")
      .def("set_time_step", &L::set_time_step, nb::arg("t"))
      .def(
          "force",
          [](L& l) {
            std::size_t shape[4] = {std::size_t(l.nx()), std::size_t(l.ny()), std::size_t(l.nz()),
                                    3};
            return nb::ndarray<nb::numpy, T>(l.force_data(), 4, shape, nb::handle());
          },
          nb::rv_policy::reference_internal, "writeable view (nx, ny, nz, 3) of the force field")
      .def(
          "phase",
          [](L& l) {
            std::size_t shape[3] = {std::size_t(l.nx()), std::size_t(l.ny()), std::size_t(l.nz())};
            return nb::ndarray<nb::numpy, std::uint8_t>(l.phase_data(), 3, shape, nb::handle());
          },
          nb::rv_policy::reference_internal, "writeable view (nx, ny, nz) of the phase field")
      .def("set_tau", &L::set_tau, nb::arg("phase"), nb::arg("tau"))
      .def("tau", &L::tau, nb::arg("phase"))
      .def(
          "set_walls_z",
          [](L& l, bool enabled, std::array<double, 3> lo, std::array<double, 3> hi) {
            l.set_walls_z(enabled, lo.data(), hi.data());
          },
          nb::arg("enabled"), nb::arg("u_lo"), nb::arg("u_hi"))
      .def(
          "init_equilibrium",
          [](L& l, double rho, std::array<double, 3> u) { l.init_equilibrium(rho, u.data()); },
          nb::arg("rho"), nb::arg("u"))
      .def(
          "init_equilibrium_fields",
          [](L& l, ArrIn rho, ArrIn u) {
            check_size(rho, l.size(), "rho");
            check_size(u, 3 * l.size(), "u");
            l.init_equilibrium_fields(rho.data(), u.data());
          },
          nb::arg("rho"), nb::arg("u"))
      .def("set_force_planes", &L::set_force_planes, nb::arg("first"), nb::arg("count"),
           "Only x planes first .. first + count - 1 (periodic) hold a force; the rest must be "
           "exactly +0 (their collisions skip it, same bits).")
      .def(
          "set_background_lines",
          [](L& l, std::optional<ArrIn> line_force, std::optional<ArrIn> scale_by_phase) {
            if (!line_force) return l.set_background_lines(nullptr, nullptr);
            check_size(*line_force, 3 * std::int64_t(l.nx()) * l.ny(), "line_force");
            if (!scale_by_phase) throw std::invalid_argument("scale_by_phase: required");
            check_size(*scale_by_phase, 256, "scale_by_phase");
            l.set_background_lines(line_force->data(), scale_by_phase->data());
          },
          nb::arg("line_force").none(), nb::arg("scale_by_phase").none() = nb::none(),
          "Outside the force planes the force is scale_by_phase[phase] * line_force[i, j] "
          "(constant along z), computed instead of read (same bits); None: +0 there.")
      .def_prop_ro("background_lines", &L::background_lines)
      .def(
          "run_split",
          [](L& l, int hold_first, int hold_count, bool free_forced) {
            nb::gil_scoped_release release;
            return l.run_split(hold_first, hold_count, free_forced);
          },
          nb::arg("hold_first"), nb::arg("hold_count"), nb::arg("free_forced") = true,
          "One step through the coupled solver's split path (same bits as run(1)); without "
          "free_forced the free planes take the background force (+0 or the background lines).")
      .def(
          "run",
          [](L& l, std::int64_t n) {
            nb::gil_scoped_release release;
            return l.run(n);
          },
          nb::arg("n"))
      .def(
          "node_macroscopic",
          [](const L& l, std::int64_t idx) {
            if (idx < 0 || idx >= l.size()) throw std::out_of_range("node index");
            double rho, u[3];
            l.node_macroscopic(idx, rho, u);
            return nb::make_tuple(rho, nb::make_tuple(u[0], u[1], u[2]));
          },
          nb::arg("idx"))
      .def(
          "line_velocity",
          [](const L& l, int i, int j, int k0, int len, Arr u) {
            if (i < 0 || i >= l.nx() || j < 0 || j >= l.ny() || k0 < 0 || len < 0 ||
                k0 + len > l.nz())
              throw std::out_of_range("line segment outside the lattice");
            check_size(u, 3 * std::int64_t(len), "u");
            l.line_velocity(i, j, k0, len, u.data());
          },
          nb::arg("i"), nb::arg("j"), nb::arg("k0"), nb::arg("length"), nb::arg("u_out"))
      .def(
          "macroscopic",
          [](const L& l, Arr rho, Arr u) {
            check_size(rho, l.size(), "rho");
            check_size(u, 3 * l.size(), "u");
            l.macroscopic(rho.data(), u.data());
          },
          nb::arg("rho_out"), nb::arg("u_out"))
      .def(
          "get_populations",
          [](const L& l, Arr f) {
            check_size(f, 19 * l.size(), "f");
            l.get_populations(f.data());
          },
          nb::arg("f_out"))
      .def(
          "set_populations",
          [](L& l, ArrIn f) {
            check_size(f, 19 * l.size(), "f");
            l.set_populations(f.data());
          },
          nb::arg("f"))
      .def_prop_ro("storage_size", &L::storage_size)
      .def_prop_ro("resident_size", &L::resident_size,
                   "populations held in memory (ghost nodes and padding included)")
      .def(
          "get_storage",
          [](const L& l, Arr s) {
            check_size(s, l.storage_size(), "storage");
            bool odd = false;
            l.get_storage(s.data(), odd);
            return odd;
          },
          nb::arg("s_out"), "Copy the raw storage into s_out; returns the AA parity.")
      .def(
          "set_storage",
          [](L& l, ArrIn s, bool odd) {
            check_size(s, l.storage_size(), "storage");
            l.set_storage(s.data(), odd);
          },
          nb::arg("s"), nb::arg("odd"));
}

}  // namespace

void bind_lattice(nb::module_& m) {
  nb::enum_<Collision>(m, "Collision").value("BGK", Collision::BGK).value("TRT", Collision::TRT);
  nb::class_<StepStatus>(m, "StepStatus")
      .def_ro("steps_done", &StepStatus::steps_done)
      .def_ro("code", &StepStatus::code)
      .def_ro("max_mach", &StepStatus::max_mach);
  bind_one<double>(m, "Lattice64");
  bind_one<float>(m, "Lattice32");
  m.attr("MACH_LIMIT") = rbcflow::lattice::kMachLimit;
  m.def(
      "stream_update_bandwidth_GBps",
      [](std::int64_t bytes_per_array, int repeats) {
        nb::gil_scoped_release release;
        return rbcflow::lattice::stream_update_bandwidth_GBps(bytes_per_array, repeats);
      },
      nb::arg("bytes_per_array"), nb::arg("repeats") = 5);
  m.def(
      "collision_sweep_seconds",
      [](std::int64_t nodes, const std::string& precision, Collision c, int repeats,
         bool serial) {
        if (precision != "fp64" && precision != "fp32")
          throw std::invalid_argument("precision must be 'fp64' or 'fp32'");
        nb::gil_scoped_release release;
        return precision == "fp64"
                   ? rbcflow::lattice::collision_sweep_seconds<double>(nodes, c, repeats, serial)
                   : rbcflow::lattice::collision_sweep_seconds<float>(nodes, c, repeats, serial);
      },
      nb::arg("nodes"), nb::arg("precision") = "fp64", nb::arg("collision") = Collision::BGK,
      nb::arg("repeats") = 20, nb::arg("serial") = false);
}
