// Bindings of the predictor, the geometry and the controller (CONVENTIONS.md API).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "formation/controller.hpp"
#include "formation/geometry.hpp"
#include "formation/kernels.hpp"
#include "formation/plan.hpp"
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

// Neighbours as rows [x, y, theta, v, omega] (step, plan_cost): None, a (K, 5) float64
// array or a sequence of 5-sequences.
std::vector<Neighbour> neighbours_from(const py::object& o) {
  std::vector<Neighbour> out;
  if (o.is_none()) return out;
  py::array_t<double, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(o);
  } catch (const py::error_already_set&) {
  }
  if (!a || a.ndim() != 2 || a.shape(1) != 5)
    throw py::value_error("neighbours: expected None or rows of [x, y, theta, v, omega] (shape (K, 5))");
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.shape(0); ++i)
    out.push_back(Neighbour{Pose2{d[5 * i], d[5 * i + 1], d[5 * i + 2]}, Twist2{d[5 * i + 3], d[5 * i + 4]}});
  return out;
}

// A plan as one float64 row (step_batch): v, omega, accel, alpha, v_lo, v_hi, omega_lo,
// omega_hi, period, steps, lag, hold.
constexpr py::ssize_t kPlanColumns = 12;

bool plan_from_row(const double* r, Plan* p) {
  if (!(r[9] >= 1.0)) return false;  // steps < 1 or NaN: no plan in this row
  p->twist = Twist2{r[0], r[1]};
  p->accel = r[2];
  p->alpha = r[3];
  p->v_lo = r[4];
  p->v_hi = r[5];
  p->omega_lo = r[6];
  p->omega_hi = r[7];
  p->period = r[8];
  p->steps = r[9] < 10000.0 ? static_cast<int>(r[9]) : 10001;  // too many: invalid below
  p->lag = r[10];
  p->hold = r[11] >= 0.0 && r[11] < 10000.0 ? static_cast<int>(r[11]) : -1;  // bad: invalid
  return true;  // an invalid plan is passed on: the step reports InvalidInput
}

void plan_to_row(const Plan& p, double* r) {
  const bool ok = p.valid();
  const double v[kPlanColumns] = {p.twist.v, p.twist.omega, p.accel, p.alpha, p.v_lo,
                                  p.v_hi, p.omega_lo, p.omega_hi, p.period,
                                  ok ? double(p.steps) : 0.0, p.lag, double(p.hold)};
  for (py::ssize_t k = 0; k < kPlanColumns; ++k) r[k] = v[k];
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
                       int refine_samples, double weight_heading, double heading_own_rate, double weight_heading_leaf,
                       double heading_band, double weight_heading_near, double safe_distance,
                       double weight_separation, double contact_distance) {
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
             c.weight_heading = weight_heading;
             c.heading_own_rate = heading_own_rate;
             c.weight_heading_leaf = weight_heading_leaf;
             c.heading_band = heading_band;
             c.weight_heading_near = weight_heading_near;
             c.safe_distance = safe_distance;
             c.weight_separation = weight_separation;
             c.contact_distance = contact_distance;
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
           py::arg("refine_samples") = ControllerConfig{}.refine_samples,
           py::arg("weight_heading") = ControllerConfig{}.weight_heading,
           py::arg("heading_own_rate") = ControllerConfig{}.heading_own_rate,
           py::arg("weight_heading_leaf") = ControllerConfig{}.weight_heading_leaf,
           py::arg("heading_band") = ControllerConfig{}.heading_band,
           py::arg("weight_heading_near") = ControllerConfig{}.weight_heading_near,
           py::arg("safe_distance") = ControllerConfig{}.safe_distance,
           py::arg("weight_separation") = ControllerConfig{}.weight_separation,
           py::arg("contact_distance") = ControllerConfig{}.contact_distance)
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
      .def_readwrite("weight_heading", &ControllerConfig::weight_heading)
      .def_readwrite("heading_own_rate", &ControllerConfig::heading_own_rate)
      .def_readwrite("weight_heading_leaf", &ControllerConfig::weight_heading_leaf)
      .def_readwrite("heading_band", &ControllerConfig::heading_band)
      .def_readwrite("weight_heading_near", &ControllerConfig::weight_heading_near)
      .def_readwrite("safe_distance", &ControllerConfig::safe_distance)
      .def_readwrite("weight_separation", &ControllerConfig::weight_separation)
      .def_readwrite("contact_distance", &ControllerConfig::contact_distance)
      .def("validate", &ControllerConfig::validate);

  py::class_<Plan>(m, "Plan",
                   "What a robot shares beyond its velocity: its chosen plan (eq. 10), compact. "
                   "Period j has twist + (accel, alpha) * period * j, each clipped to its [lo, hi].")
      .def(py::init([](const Twist2& twist, double accel, double alpha, double v_lo, double v_hi,
                       double omega_lo, double omega_hi, double period, int steps, double lag,
                       int hold) {
             Plan p;
             p.twist = twist;
             p.accel = accel;
             p.alpha = alpha;
             p.v_lo = v_lo;
             p.v_hi = v_hi;
             p.omega_lo = omega_lo;
             p.omega_hi = omega_hi;
             p.period = period;
             p.steps = steps;
             p.lag = lag;
             p.hold = hold;
             if (!p.valid())
               throw py::value_error("Plan: fields must be finite with v_lo <= v_hi, omega_lo <= "
                                     "omega_hi, period > 0, 1 <= steps <= 10000, 0 <= hold < steps and 0 <= lag < 1e6");
             return p;
           }),
           py::arg("twist"), py::arg("accel") = 0.0, py::arg("alpha") = 0.0,
           py::arg("v_lo") = -std::numeric_limits<double>::max(),
           py::arg("v_hi") = std::numeric_limits<double>::max(),
           py::arg("omega_lo") = -std::numeric_limits<double>::max(),
           py::arg("omega_hi") = std::numeric_limits<double>::max(), py::arg("period") = 0.1,
           py::arg("steps") = 1, py::arg("lag") = 0.1, py::arg("hold") = 0)
      .def_readwrite("twist", &Plan::twist)
      .def_readwrite("accel", &Plan::accel)
      .def_readwrite("alpha", &Plan::alpha)
      .def_readwrite("v_lo", &Plan::v_lo)
      .def_readwrite("v_hi", &Plan::v_hi)
      .def_readwrite("omega_lo", &Plan::omega_lo)
      .def_readwrite("omega_hi", &Plan::omega_hi)
      .def_readwrite("period", &Plan::period)
      .def_readwrite("steps", &Plan::steps)
      .def_readwrite("lag", &Plan::lag)
      .def_readwrite("hold", &Plan::hold)
      .def("at", &Plan::at, py::arg("j"), "Velocity of the plan's period j (clipped, held after the last)")
      .def("at_time", &Plan::at_time, py::arg("t"), "Velocity t [s] after the start of the first period")
      .def("valid", &Plan::valid)
      .def(
          "to_row",
          [](const Plan& p) {
            py::array_t<double> a(kPlanColumns);
            plan_to_row(p, a.mutable_data());
            return a;
          },
          "The plan as a step_batch row [v, omega, accel, alpha, v_lo, v_hi, omega_lo, "
          "omega_hi, period, steps, lag, hold]")
      .def(
          "to_bytes",
          [](const Plan& p) {
            std::uint8_t buf[kPlanWireBytes];
            encode_plan(p, buf);
            return py::bytes(reinterpret_cast<const char*>(buf), kPlanWireBytes);
          },
          "The wire form (39 bytes; lag is not sent)")
      .def_static(
          "from_bytes",
          [](const py::bytes& b, double lag) {
            const std::string s = b;
            Plan p;
            if (!decode_plan(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), lag, &p))
              throw py::value_error("Plan.from_bytes: not a valid plan (" + std::to_string(s.size()) +
                                    " bytes; expected " + std::to_string(kPlanWireBytes) +
                                    ", version " + std::to_string(kPlanWireVersion) + ")");
            return p;
          },
          py::arg("data"), py::arg("lag") = 0.1, "Decodes the wire form; lag [s] as received")
      .def("__repr__", [](const Plan& p) {
        return "Plan(twist=Twist2(v=" + fmt(p.twist.v) + ", omega=" + fmt(p.twist.omega) + "), accel=" +
               fmt(p.accel) + ", alpha=" + fmt(p.alpha) + ", steps=" + std::to_string(p.steps) +
               ", lag=" + fmt(p.lag) + ")";
      });

  py::class_<StepResult>(m, "StepResult", "Outcome of one control step")
      .def_readonly("twist", &StepResult::twist)
      .def_readonly("cost", &StepResult::cost)
      .def_readonly("accel", &StepResult::accel)
      .def_readonly("alpha", &StepResult::alpha)
      .def_readonly("status", &StepResult::status)
      .def_readonly("evaluations", &StepResult::evaluations)
      .def_readonly("solve_time", &StepResult::solve_time)
      .def_property_readonly(
          "plan",
          [](const StepResult& r) -> py::object {
            if (!r.plan.valid()) return py::none();
            return py::cast(r.plan);
          },
          "What this robot sends its own followers (None when the step was not OK)")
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
      // The plain call first: pybind11 tries overloads in order, and this one has no
      // keyword handling or plan copy on the hot path.
      .def("step",
           static_cast<StepResult (FormationController::*)(const Pose2&, const Twist2&,
                                                           const Twist2&, const Slot&) noexcept>(
               &FormationController::step),
           py::arg("leader"), py::arg("leader_twist"), py::arg("own_twist"), py::arg("slot"),
           py::call_guard<py::gil_scoped_release>())
      .def(
          "step",
          [](FormationController& c, const Pose2& leader, const Twist2& leader_twist,
             const Twist2& own_twist, const Slot& slot, const py::object& leader_plan, int leads,
             const py::object& neighbours) {
            Plan plan;
            const bool has_plan = !leader_plan.is_none();
            if (has_plan) {
              if (!py::isinstance<Plan>(leader_plan))
                throw py::type_error("leader_plan: expected formation_cpp.Plan or None, got " +
                                     py::str(leader_plan.get_type()).cast<std::string>());
              plan = leader_plan.cast<Plan>();
            }
            const std::vector<Neighbour> nb = neighbours_from(neighbours);
            py::gil_scoped_release release;
            return c.step(leader, leader_twist, own_twist, slot, has_plan ? &plan : nullptr, leads,
                          nb.data(), static_cast<int>(nb.size()));
          },
          py::arg("leader"), py::arg("leader_twist"), py::arg("own_twist"), py::arg("slot"),
          py::kw_only(), py::arg("leader_plan") = py::none(), py::arg("leads") = 0,
          py::arg("neighbours") = py::none(),
          "One control period: L's pose in F's frame, L's velocity, F's velocity, desired slot; "
          "leader_plan: the leader's StepResult.plan as received (None: velocity only); leads: "
          "generations of followers below this robot (0 none, 1 followers that lead nobody, "
          ">= 2 deeper; True counts as 1), which sets the heading term; neighbours: other robots "
          "to keep safe_distance from, rows [x, y, theta, v, omega] in F's frame (None: none)")
      .def(
          "plan_cost",
          [](const FormationController& c, const Pose2& leader, const Twist2& leader_twist,
             const Twist2& own_twist, const Slot& slot, double accel, double alpha,
             const py::object& leader_plan, int leads, const py::object& neighbours) {
            Plan plan;
            const bool has_plan = !leader_plan.is_none();
            if (has_plan) {
              if (!py::isinstance<Plan>(leader_plan))
                throw py::type_error("leader_plan: expected formation_cpp.Plan or None");
              plan = leader_plan.cast<Plan>();
            }
            const std::vector<Neighbour> nb = neighbours_from(neighbours);
            return c.plan_cost(leader, leader_twist, own_twist, slot, accel, alpha,
                               has_plan ? &plan : nullptr, leads, nb.data(),
                               static_cast<int>(nb.size()));
          },
          py::arg("leader"), py::arg("leader_twist"), py::arg("own_twist"), py::arg("slot"),
          py::arg("accel"), py::arg("alpha"), py::kw_only(), py::arg("leader_plan") = py::none(),
          py::arg("leads") = 0, py::arg("neighbours") = py::none(),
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
             const py::array& own_twists, const py::array& slots, const py::object& leader_plans,
             const py::object& plans_out, const py::object& leads, const py::object& neighbours) {
            const double* L = checked_rows(leaders, "leaders", -1, 3);
            const py::ssize_t n = leaders.shape(0);
            const double* LT = checked_rows(leader_twists, "leader_twists", n, 2);
            const double* OT = checked_rows(own_twists, "own_twists", n, 2);
            const double* S = checked_rows(slots, "slots", n, 2);
            const double* LP = nullptr;
            if (!leader_plans.is_none()) {
              if (!py::isinstance<py::array>(leader_plans))
                throw py::type_error("leader_plans: expected a float64 array or None");
              LP = checked_rows(leader_plans.cast<py::array>(), "leader_plans", n, kPlanColumns);
            }
            const int* LD = nullptr;
            py::array_t<int> leads_arr;
            if (!leads.is_none()) {
              const char kind = py::isinstance<py::array>(leads) ? py::array(leads).dtype().kind() : 0;
              if (kind != 'b' && kind != 'i' && kind != 'u')
                throw py::type_error("leads: expected an integer or bool array of shape (N,) or None");
              leads_arr = py::array_t<int, py::array::c_style | py::array::forcecast>(leads);
              if (leads_arr.ndim() != 1 || leads_arr.shape(0) != n)
                throw py::value_error("leads: expected shape (" + std::to_string(n) + ",)");
              LD = leads_arr.data();
            }
            const double* NB = nullptr;
            py::ssize_t n_nb = 0;
            if (!neighbours.is_none()) {
              if (!py::isinstance<py::array>(neighbours))
                throw py::type_error("neighbours: expected a float64 array of shape (N, K, 5) or None");
              py::array na = neighbours.cast<py::array>();
              if (na.dtype().kind() != 'f' || na.itemsize() != 8)
                throw py::type_error("neighbours: expected a float64 array");
              if (na.ndim() != 3 || na.shape(0) != n || na.shape(2) != 5)
                throw py::value_error("neighbours: expected shape (" + std::to_string(n) + ", K, 5)");
              if (!(na.flags() & py::array::c_style))
                throw py::value_error("neighbours: array must be C-contiguous (use np.ascontiguousarray)");
              NB = static_cast<const double*>(na.data());
              n_nb = na.shape(1);
            }
            std::vector<Neighbour> nb_row(static_cast<std::size_t>(n_nb));
            double* PO = nullptr;
            if (!plans_out.is_none()) {
              if (!py::isinstance<py::array>(plans_out))
                throw py::type_error("plans_out: expected a writable float64 array or None");
              py::array po = plans_out.cast<py::array>();
              checked_rows(po, "plans_out", n, kPlanColumns);
              if (!po.writeable()) throw py::value_error("plans_out: array is read-only");
              PO = static_cast<double*>(po.mutable_data());
            }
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
                Plan plan;
                const bool has_plan = LP && plan_from_row(LP + kPlanColumns * i, &plan);
                for (py::ssize_t o = 0; o < n_nb; ++o) {
                  const double* q = NB + (i * n_nb + o) * 5;
                  nb_row[o] = Neighbour{Pose2{q[0], q[1], q[2]}, Twist2{q[3], q[4]}};
                }
                const StepResult r =
                    c.step(Pose2{L[3 * i], L[3 * i + 1], L[3 * i + 2]}, Twist2{LT[2 * i], LT[2 * i + 1]},
                           Twist2{OT[2 * i], OT[2 * i + 1]}, Slot{S[2 * i], S[2 * i + 1]},
                           has_plan ? &plan : nullptr, LD ? LD[i] : 0, nb_row.data(),
                           static_cast<int>(n_nb));
                tw[2 * i] = r.twist.v;
                tw[2 * i + 1] = r.twist.omega;
                co[i] = r.cost;
                st[i] = static_cast<int>(r.status);
                if (PO) plan_to_row(r.plan, PO + kPlanColumns * i);
              }
            }
            return py::make_tuple(twists, costs, status);
          },
          py::arg("leaders"), py::arg("leader_twists"), py::arg("own_twists"), py::arg("slots"),
          py::kw_only(), py::arg("leader_plans") = py::none(), py::arg("plans_out") = py::none(),
          py::arg("leads") = py::none(), py::arg("neighbours") = py::none(),
          "Step N followers at once (same config). Arrays float64 C-contiguous: leaders (N,3) "
          "[x, y, theta] of each leader in its follower's frame, leader_twists (N,2) [v, omega], "
          "own_twists (N,2), slots (N,2) [l, phi]. Returns (twists (N,2), costs (N,), status (N,) "
          "int32, 0 = OK). Releases the GIL. leader_plans (N,12): each leader's plan as a row "
          "[v, omega, accel, alpha, v_lo, v_hi, omega_lo, omega_hi, period, steps, lag, hold] "
          "(steps < 1 or NaN: velocity only); plans_out (N,12): filled with each row's own plan (steps 0 when "
          "the step was not OK); leads (N,) int (or bool): each row's generations of followers below it, as step()'s leads; neighbours (N, K, 5): per row the robots to keep safe_distance from, [x, y, theta, v, omega] in that follower's frame, NaN rows skipped.");
}
