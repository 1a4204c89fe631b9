// Bindings of the predictor, the geometry and the controller (CONVENTIONS.md API).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <sstream>
#include <string>

#include "formation/controller.hpp"
#include "formation/geometry.hpp"
#include "formation/kernels.hpp"
#include "formation/predictor.hpp"
#include "formation/types.hpp"

namespace py = pybind11;
using namespace formation;

namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

// A float64 C-contiguous (n, cols) array, checked without any silent conversion.
const double* checked_rows(const py::array& a, const char* name, py::ssize_t n, py::ssize_t cols) {
  if (!py::isinstance<py::array_t<double>>(a) || a.dtype().kind() != 'f' || a.itemsize() != 8)
    throw py::type_error(std::string(name) + ": expected a float64 array, got dtype " +
                         py::str(a.dtype()).cast<std::string>());
  if (a.ndim() != 2 || a.shape(1) != cols)
    throw py::value_error(std::string(name) + ": expected shape (N, " + std::to_string(cols) +
                          "), got ndim " + std::to_string(a.ndim()));
  if (n >= 0 && a.shape(0) != n)
    throw py::value_error(std::string(name) + ": expected " + std::to_string(n) + " rows, got " +
                          std::to_string(a.shape(0)));
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(std::string(name) + ": array must be C-contiguous (use np.ascontiguousarray)");
  return static_cast<const double*>(a.data());
}

double finite_arg(double v, const char* name) {
  if (!std::isfinite(v)) throw py::value_error(std::string(name) + " must be finite, got " + fmt(v));
  return v;
}

}  // namespace

void bind_core(py::module_& m) {
  py::enum_<Status>(m, "Status", "Outcome of a control step")
      .value("OK", Status::Ok, "the search ran on valid inputs")
      .value("INVALID_INPUT", Status::InvalidInput,
             "a non-finite input: the command decelerates within the limits");
  py::enum_<Method>(m, "Method", "Which search the controller runs")
      .value("PAPER", Method::Paper, "the paper's method exactly as written")
      .value("REFINED", Method::Refined, "the grid followed by finer levels (default)");

  py::class_<Pose2>(m, "Pose2", "Planar pose: x [m], y [m], theta [rad]")
      .def(py::init([](double x, double y, double theta) { return Pose2{x, y, theta}; }),
           py::arg("x") = 0.0, py::arg("y") = 0.0, py::arg("theta") = 0.0)
      .def_readwrite("x", &Pose2::x)
      .def_readwrite("y", &Pose2::y)
      .def_readwrite("theta", &Pose2::theta)
      .def("__repr__", [](const Pose2& p) {
        return "Pose2(x=" + fmt(p.x) + ", y=" + fmt(p.y) + ", theta=" + fmt(p.theta) + ")";
      })
      .def(py::pickle([](const Pose2& p) { return py::make_tuple(p.x, p.y, p.theta); },
                      [](py::tuple t) { return Pose2{t[0].cast<double>(), t[1].cast<double>(), t[2].cast<double>()}; }));

  py::class_<Twist2>(m, "Twist2", "Unicycle velocity: v [m/s], omega [rad/s]")
      .def(py::init([](double v, double omega) { return Twist2{v, omega}; }), py::arg("v") = 0.0,
           py::arg("omega") = 0.0)
      .def_readwrite("v", &Twist2::v)
      .def_readwrite("omega", &Twist2::omega)
      .def("__repr__", [](const Twist2& t) {
        return "Twist2(v=" + fmt(t.v) + ", omega=" + fmt(t.omega) + ")";
      })
      .def(py::pickle([](const Twist2& t) { return py::make_tuple(t.v, t.omega); },
                      [](py::tuple t) { return Twist2{t[0].cast<double>(), t[1].cast<double>()}; }));

  py::class_<Limits>(m, "Limits", "Velocity [m/s, rad/s] and acceleration [m/s^2, rad/s^2] limits")
      .def(py::init([](double v_min, double v_max, double omega_max, double a_max, double alpha_max) {
             Limits l{v_min, v_max, omega_max, a_max, alpha_max};
             l.validate();
             return l;
           }),
           py::arg("v_min") = Limits{}.v_min, py::arg("v_max") = Limits{}.v_max,
           py::arg("omega_max") = Limits{}.omega_max, py::arg("a_max") = Limits{}.a_max,
           py::arg("alpha_max") = Limits{}.alpha_max)
      .def_readwrite("v_min", &Limits::v_min)
      .def_readwrite("v_max", &Limits::v_max)
      .def_readwrite("omega_max", &Limits::omega_max)
      .def_readwrite("a_max", &Limits::a_max)
      .def_readwrite("alpha_max", &Limits::alpha_max)
      .def("validate", &Limits::validate)
      .def("__repr__", [](const Limits& l) {
        return "Limits(v_min=" + fmt(l.v_min) + ", v_max=" + fmt(l.v_max) + ", omega_max=" +
               fmt(l.omega_max) + ", a_max=" + fmt(l.a_max) + ", alpha_max=" + fmt(l.alpha_max) + ")";
      });

  py::class_<Slot>(m, "Slot", "Leader-follower slot: l [m], phi [rad] in [0, 2*pi)")
      .def(py::init([](double l, double phi) { return Slot{l, phi}; }), py::arg("l") = Slot{}.l,
           py::arg("phi") = Slot{}.phi)
      .def_readwrite("l", &Slot::l)
      .def_readwrite("phi", &Slot::phi)
      .def("__repr__", [](const Slot& s) { return "Slot(l=" + fmt(s.l) + ", phi=" + fmt(s.phi) + ")"; });

  py::class_<SlotError>(m, "SlotError", "Formation error of eq. (6): e_l [m], e_phi [rad]")
      .def(py::init<>())
      .def_readwrite("e_l", &SlotError::e_l)
      .def_readwrite("e_phi", &SlotError::e_phi)
      .def("__repr__", [](const SlotError& e) {
        return "SlotError(e_l=" + fmt(e.e_l) + ", e_phi=" + fmt(e.e_phi) + ")";
      });

  py::class_<MarkMeasurement>(m, "MarkMeasurement",
                              "What F's camera measures of L's mark: distance [m], bearing [rad], azimuth [rad]")
      .def(py::init<>())
      .def_readwrite("distance", &MarkMeasurement::distance)
      .def_readwrite("bearing", &MarkMeasurement::bearing)
      .def_readwrite("azimuth", &MarkMeasurement::azimuth)
      .def("__repr__", [](const MarkMeasurement& mm) {
        return "MarkMeasurement(distance=" + fmt(mm.distance) + ", bearing=" + fmt(mm.bearing) +
               ", azimuth=" + fmt(mm.azimuth) + ")";
      });

  m.def(
      "kernel_variants",
      []() {
        const KernelVariants k = kernel_variants();
        py::dict d;
        d["controller"] = k.controller;
        d["ring_decoder"] = k.ring_decoder;
        d["colour_classification"] = k.colour_classification;
        return d;
      },
      "The instruction-set variant of each hot loop chosen on this CPU: {'controller': "
      "'avx512' | 'avx2+fma' | 'generic', 'ring_decoder': 'avx2' | 'generic', "
      "'colour_classification': 'avx2' | 'split'}. All variants give the same results.");

  // Predictor and geometry: pure functions.
  m.def("predict", &predict, py::arg("pose"), py::arg("twist"), py::arg("dt"),
        "Exact pose after constant twist for dt seconds (paper eq. 4, continuous at omega = 0)");
  m.def("sinc", &sinc, py::arg("h"), "sin(h)/h, 1 at 0");
  m.def(
      "rollout",
      [](const Pose2& pose, const std::vector<Twist2>& twists, double dt) {
        std::vector<Pose2> out(twists.size());
        rollout(pose, twists.data(), twists.size(), dt, out.data());
        return out;
      },
      py::arg("pose"), py::arg("twists"), py::arg("dt"),
      "Poses after each of a sequence of velocities, each held for dt");
  m.def("wrap_pi", &wrap_pi, py::arg("angle"), "Wrap to (-pi, pi]");
  m.def("wrap_2pi", &wrap_2pi, py::arg("angle"), "Wrap to [0, 2*pi)");
  m.def("relative", &relative, py::arg("a"), py::arg("b"), "b expressed in the frame of a");
  m.def("compose", &compose, py::arg("a"), py::arg("b"), "a * b");
  m.def("inverse", &inverse, py::arg("pose"), "pose^-1");
  m.def("slot_from_relative", &slot_from_relative, py::arg("leader"),
        "Measured (l, phi) from L's pose in F's body frame");
  m.def("follower_in_leader", &follower_in_leader, py::arg("slot"), py::arg("relative_heading") = 0.0,
        "F's pose in L's frame for a slot and F's heading relative to L's");
  m.def("slot_error", &slot_error, py::arg("desired"), py::arg("measured"),
        "e_l = l_d - l, e_phi = wrap(phi_d - phi)");
  m.def(
      "relative_pose_from_mark",
      [](double distance, double bearing, double azimuth) {
        if (!(finite_arg(distance, "distance") >= 0.0))
          throw py::value_error("distance must be >= 0, got " + fmt(distance));
        finite_arg(bearing, "bearing");
        finite_arg(azimuth, "azimuth");
        return relative_pose_from_mark(distance, bearing, azimuth);
      },
      py::arg("distance"), py::arg("bearing"), py::arg("azimuth"),
      "L's pose in F's frame from distance [m], bearing [rad] and azimuth [rad] of L's mark");
  m.def("mark_from_relative", &mark_from_relative, py::arg("leader"),
        "What F would measure of L's mark (inverse of relative_pose_from_mark)");

  py::class_<ControllerConfig>(m, "ControllerConfig", "Controller configuration (units in docs)")
      .def(py::init([](double period, int horizon, int samples_v, int samples_omega, const Limits& limits,
                       Method method, double weight_l, double weight_phi, bool phi_as_arc,
                       double terminal_weight, double weight_omega, int refine_levels,
                       int refine_samples) {
             ControllerConfig c;
             c.period = period;
             c.horizon = horizon;
             c.samples_v = samples_v;
             c.samples_omega = samples_omega;
             c.limits = limits;
             c.method = method;
             c.weight_l = weight_l;
             c.weight_phi = weight_phi;
             c.phi_as_arc = phi_as_arc;
             c.terminal_weight = terminal_weight;
             c.weight_omega = weight_omega;
             c.refine_levels = refine_levels;
             c.refine_samples = refine_samples;
             c.validate();
             return c;
           }),
           py::arg("period") = ControllerConfig{}.period, py::arg("horizon") = ControllerConfig{}.horizon,
           py::arg("samples_v") = ControllerConfig{}.samples_v,
           py::arg("samples_omega") = ControllerConfig{}.samples_omega, py::arg("limits") = Limits{},
           py::arg("method") = ControllerConfig{}.method, py::arg("weight_l") = ControllerConfig{}.weight_l,
           py::arg("weight_phi") = ControllerConfig{}.weight_phi,
           py::arg("phi_as_arc") = ControllerConfig{}.phi_as_arc,
           py::arg("terminal_weight") = ControllerConfig{}.terminal_weight,
           py::arg("weight_omega") = ControllerConfig{}.weight_omega,
           py::arg("refine_levels") = ControllerConfig{}.refine_levels,
           py::arg("refine_samples") = ControllerConfig{}.refine_samples)
      .def_readwrite("period", &ControllerConfig::period)
      .def_readwrite("horizon", &ControllerConfig::horizon)
      .def_readwrite("samples_v", &ControllerConfig::samples_v)
      .def_readwrite("samples_omega", &ControllerConfig::samples_omega)
      .def_readwrite("limits", &ControllerConfig::limits)
      .def_readwrite("method", &ControllerConfig::method)
      .def_readwrite("weight_l", &ControllerConfig::weight_l)
      .def_readwrite("weight_phi", &ControllerConfig::weight_phi)
      .def_readwrite("phi_as_arc", &ControllerConfig::phi_as_arc)
      .def_readwrite("terminal_weight", &ControllerConfig::terminal_weight)
      .def_readwrite("weight_omega", &ControllerConfig::weight_omega)
      .def_readwrite("refine_levels", &ControllerConfig::refine_levels)
      .def_readwrite("refine_samples", &ControllerConfig::refine_samples)
      .def("validate", &ControllerConfig::validate);

  py::class_<StepResult>(m, "StepResult", "Outcome of one control step")
      .def_readonly("twist", &StepResult::twist)
      .def_readonly("cost", &StepResult::cost)
      .def_readonly("accel", &StepResult::accel)
      .def_readonly("alpha", &StepResult::alpha)
      .def_readonly("status", &StepResult::status)
      .def_readonly("evaluations", &StepResult::evaluations)
      .def_readonly("solve_time", &StepResult::solve_time)
      .def("__repr__", [](const StepResult& r) {
        return "StepResult(twist=Twist2(v=" + fmt(r.twist.v) + ", omega=" + fmt(r.twist.omega) +
               "), cost=" + fmt(r.cost) + ", status=" + to_string(r.status) + ")";
      });

  py::class_<FormationController>(m, "FormationController",
                                  "Acceleration-window predictive l-phi controller (paper section III)")
      .def(py::init<const ControllerConfig&>(), py::arg("config"))
      .def_property_readonly("config", &FormationController::config)
      .def_property_readonly("last_command", &FormationController::last_command)
      .def("reset", &FormationController::reset)
      .def("step", &FormationController::step, py::arg("leader"), py::arg("leader_twist"),
           py::arg("own_twist"), py::arg("slot"), py::call_guard<py::gil_scoped_release>(),
           "One control period: L's pose in F's frame, L's velocity, F's velocity, desired slot")
      .def("plan_cost", &FormationController::plan_cost, py::arg("leader"), py::arg("leader_twist"),
           py::arg("own_twist"), py::arg("slot"), py::arg("accel"), py::arg("alpha"),
           "Cost V of eq. (8) for one constant-acceleration plan (double precision, libm)")
      .def(
          "velocity_sequence",
          [](const FormationController& c, const Twist2& own, double accel, double alpha) {
            std::vector<Twist2> out(c.config().horizon);
            c.velocity_sequence(own, accel, alpha, out.data());
            return out;
          },
          py::arg("own_twist"), py::arg("accel"), py::arg("alpha"),
          "The velocity sequence of eq. (10) for a plan")
      .def(
          "step_batch",
          [](FormationController& c, const py::array& leaders, const py::array& leader_twists,
             const py::array& own_twists, const py::array& slots) {
            const double* L = checked_rows(leaders, "leaders", -1, 3);
            const py::ssize_t n = leaders.shape(0);
            const double* LT = checked_rows(leader_twists, "leader_twists", n, 2);
            const double* OT = checked_rows(own_twists, "own_twists", n, 2);
            const double* S = checked_rows(slots, "slots", n, 2);
            py::array_t<double> twists({n, static_cast<py::ssize_t>(2)});
            py::array_t<double> costs(n);
            py::array_t<int> status(n);
            double* tw = twists.mutable_data();
            double* co = costs.mutable_data();
            int* st = status.mutable_data();
            {
              py::gil_scoped_release release;
              for (py::ssize_t i = 0; i < n; ++i) {
                // Each row is its own follower: the fallback must not carry one row's
                // last command into the next.
                c.reset();
                const StepResult r =
                    c.step(Pose2{L[3 * i], L[3 * i + 1], L[3 * i + 2]}, Twist2{LT[2 * i], LT[2 * i + 1]},
                           Twist2{OT[2 * i], OT[2 * i + 1]}, Slot{S[2 * i], S[2 * i + 1]});
                tw[2 * i] = r.twist.v;
                tw[2 * i + 1] = r.twist.omega;
                co[i] = r.cost;
                st[i] = static_cast<int>(r.status);
              }
            }
            return py::make_tuple(twists, costs, status);
          },
          py::arg("leaders"), py::arg("leader_twists"), py::arg("own_twists"), py::arg("slots"),
          "Step N followers at once (same config). Arrays float64 C-contiguous: leaders (N,3) "
          "[x, y, theta] of each leader in its follower's frame, leader_twists (N,2) [v, omega], "
          "own_twists (N,2), slots (N,2) [l, phi]. Returns (twists (N,2), costs (N,), status (N,) "
          "int32, 0 = OK). Releases the GIL.");
}
