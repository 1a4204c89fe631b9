// Bindings of the neighbour velocity estimator (formation/neighbours.hpp).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>
#include <vector>

#include "formation/neighbours.hpp"
#include "formation/types.hpp"

namespace py = pybind11;
using namespace formation;

void bind_neighbours(py::module_& m) {
  py::class_<NeighbourVelocityConfig>(m, "NeighbourVelocityConfig",
                                      "Neighbour velocity estimator settings (docs/controller.md)")
      .def(py::init([](double smoothing, double max_gap, double v_limit, double omega_limit) {
             NeighbourVelocityConfig c{smoothing, max_gap, v_limit, omega_limit};
             c.validate();
             return c;
           }),
           py::arg("smoothing") = 0.3, py::arg("max_gap") = 0.25, py::arg("v_limit") = 2.0,
           py::arg("omega_limit") = 3.0)
      .def_readwrite("smoothing", &NeighbourVelocityConfig::smoothing)
      .def_readwrite("max_gap", &NeighbourVelocityConfig::max_gap)
      .def_readwrite("v_limit", &NeighbourVelocityConfig::v_limit)
      .def_readwrite("omega_limit", &NeighbourVelocityConfig::omega_limit)
      .def("validate", &NeighbourVelocityConfig::validate);

  py::class_<NeighbourVelocities>(
      m, "NeighbourVelocities",
      "One robot's estimates of the velocities of the robots it sees, from successive "
      "sightings of their marks with its own motion taken out")
      .def(py::init<const NeighbourVelocityConfig&>(), py::arg("config") = NeighbourVelocityConfig{})
      .def(
          "update",
          [](NeighbourVelocities& self, double t, double own_v, double own_omega,
             py::array_t<long long, py::array::c_style | py::array::forcecast> ids,
             py::array_t<double, py::array::c_style | py::array::forcecast> poses) {
            if (ids.ndim() != 1) throw Error("NeighbourVelocities.update: ids must be 1-D (K,)");
            const auto k = ids.shape(0);
            if (poses.ndim() != 2 || poses.shape(0) != k || poses.shape(1) != 3)
              throw Error("NeighbourVelocities.update: poses must be (K, 3) for K = " +
                          std::to_string(k) + " ids");
            std::vector<int> id(static_cast<std::size_t>(k));
            std::vector<Pose2> p(static_cast<std::size_t>(k));
            std::vector<Twist2> out(static_cast<std::size_t>(k));
            const long long* ip = ids.data();
            const double* pp = poses.data();
            for (py::ssize_t j = 0; j < k; ++j) {
              id[j] = ip[j] < 0 || ip[j] > 0x7fffffff ? -1 : static_cast<int>(ip[j]);
              p[j] = Pose2{pp[3 * j], pp[3 * j + 1], pp[3 * j + 2]};
            }
            self.update(t, Twist2{own_v, own_omega}, id.data(), p.data(), static_cast<int>(k),
                        out.data());
            py::array_t<double> res({k, static_cast<py::ssize_t>(2)});
            double* r = res.mutable_data();
            for (py::ssize_t j = 0; j < k; ++j) {
              r[2 * j] = out[j].v;
              r[2 * j + 1] = out[j].omega;
            }
            return res;
          },
          py::arg("t"), py::arg("own_v"), py::arg("own_omega"), py::arg("ids"), py::arg("poses"),
          "One period at time t [s]; own (v, omega) over the time since the last call; ids "
          "(K,) of the robots read now (negative: skip) and their poses (K, 3) in this "
          "robot's frame. Returns (K, 2) [v, omega], NaN where no estimate yet.")
      .def("reset", &NeighbourVelocities::reset)
      .def_property_readonly("config", &NeighbourVelocities::config);
}
