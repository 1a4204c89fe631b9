// Python bindings of the vision side: Camera, MarkSpec, MarkDetector (zero-copy, GIL
// released), the mark texture and ring code.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <mutex>
#include <sstream>

#include "formation/camera.hpp"
#include "formation/detector.hpp"
#include "formation/mark.hpp"
#include "formation/types.hpp"

namespace py = pybind11;
using namespace formation;

namespace {

// A cv::Mat header over a numpy BGR image, after checking everything ourselves
// (FIELD_NOTES: py::array_t would silently convert or copy).
cv::Mat view_bgr(const py::array& a) {
  if (a.dtype().kind() != 'u' || a.dtype().itemsize() != 1) {
    throw py::type_error("image: expected a numpy array of dtype uint8 (BGR), got dtype " +
                         std::string(py::str(a.dtype())));
  }
  if (a.ndim() != 3 || a.shape(2) != 3) {
    std::ostringstream os;
    os << "image: expected shape (height, width, 3) BGR, got (";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i);
    os << (a.ndim() == 1 ? ",)" : ")");
    throw py::value_error(os.str());
  }
  if (a.shape(0) == 0 || a.shape(1) == 0) return cv::Mat();
  if (!(a.flags() & py::array::c_style))
    throw py::value_error("image: array must be C-contiguous (use numpy.ascontiguousarray)");
  if (a.shape(0) > 100000 || a.shape(1) > 100000) throw py::value_error("image: too large");
  return cv::Mat(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_8UC3,
                 const_cast<void*>(a.data()));
}

std::string design_name(AzimuthDesign d) { return azimuth_design_name(d); }

// What Python holds as a MarkDetector. A detector owns its scratch buffers (masks, blob
// labels, columns: MarkDetector::Impl in detector.cpp), so two detect() calls on one
// detector must not overlap; detect() runs without the GIL, so two Python threads could
// overlap them, and did (a segfault in BlobLabeller::label). The lock makes them take
// turns; separate detectors still run in parallel. The lock is uncontended in the usual
// one-thread case (tens of ns against a detect() of 0.5 ms and more).
struct LockedDetector {
  MarkDetector det;
  std::mutex mu;
  std::string debug_dir;  // where the debug sink writes ("": off)
};

}  // namespace

void bind_vision(py::module_& m) {
  py::class_<Camera>(m, "Camera", "Pinhole camera with OpenCV plumb_bob distortion (K and D of camera_info).")
      .def(py::init([](double fx, double fy, double cx, double cy, int width, int height,
                       std::vector<double> dist, double pitch) {
             Camera c;
             c.fx = fx;
             c.fy = fy;
             c.cx = cx;
             c.cy = cy;
             c.width = width;
             c.height = height;
             if (dist.size() != 5 && dist.size() != 4 && !dist.empty())
               throw Error("dist: expected [k1, k2, p1, p2, k3], got " + std::to_string(dist.size()) + " values");
             for (size_t i = 0; i < dist.size(); ++i) c.dist[i] = dist[i];
             c.pitch = pitch;
             c.validate();
             return c;
           }),
           py::kw_only(), py::arg("fx"), py::arg("fy"), py::arg("cx"), py::arg("cy"),
           py::arg("width"), py::arg("height"), py::arg("dist") = std::vector<double>{},
           py::arg("pitch") = 0.0,
           "pitch [rad]: tilt of the optical axis below the horizontal (positive looks down);\n"
           "project_normalized / undistort_pixel then work in the level camera's coordinates.")
      .def_static("from_yaml", &Camera::from_yaml, py::arg("path"),
                  "Reads a ROS camera_info YAML or an OpenCV FileStorage YAML.")
      .def_readwrite("fx", &Camera::fx)
      .def_readwrite("fy", &Camera::fy)
      .def_readwrite("cx", &Camera::cx)
      .def_readwrite("cy", &Camera::cy)
      .def_readwrite("width", &Camera::width)
      .def_readwrite("height", &Camera::height)
      .def_readwrite("pitch", &Camera::pitch,
                     "[rad] tilt of the optical axis below the horizontal (positive looks down)")
      .def_property(
          "dist", [](const Camera& c) { return std::vector<double>(c.dist.begin(), c.dist.end()); },
          [](Camera& c, const std::vector<double>& d) {
            if (d.size() != 5) throw Error("dist: expected 5 values");
            for (int i = 0; i < 5; ++i) c.dist[i] = d[i];
          })
      .def("validate", &Camera::validate)
      .def("project_normalized",
           [](const Camera& c, double x, double y) {
             double u, v;
             c.project_normalized(x, y, &u, &v);
             return py::make_tuple(u, v);
           })
      .def("undistort_pixel",
           [](const Camera& c, double u, double v) {
             double x, y;
             c.undistort_pixel(u, v, &x, &y);
             return py::make_tuple(x, y);
           })
      .def("__repr__", [](const Camera& c) {
        std::ostringstream os;
        os << "Camera(fx=" << c.fx << ", fy=" << c.fy << ", cx=" << c.cx << ", cy=" << c.cy
           << ", width=" << c.width << ", height=" << c.height << ", dist=[" << c.dist[0] << ", "
           << c.dist[1] << ", " << c.dist[2] << ", " << c.dist[3] << ", " << c.dist[4] << "]";
        if (c.pitch != 0.0) os << ", pitch=" << c.pitch;
        os << ")";
        return os.str();
      });

  py::enum_<AzimuthDesign>(m, "AzimuthDesign")
      .value("TRIANGLE", AzimuthDesign::Triangle)
      .value("ZIGZAG", AzimuthDesign::Zigzag)
      .value("CODED", AzimuthDesign::Coded);

  py::class_<MarkSpec>(m, "MarkSpec", "Geometry and layout of the identity mark (every ID shares it).")
      .def(py::init([](py::kwargs kw) {
        MarkSpec s;
        // The design first: it picks the default layout (MarkSpec::for_design).
        if (kw.contains("azimuth_design"))
          s = MarkSpec::for_design(parse_azimuth_design(kw["azimuth_design"].cast<std::string>()));
        for (auto item : kw) {
          const std::string k = py::str(item.first);
          py::handle v = item.second;
          if (k == "azimuth_design") continue;
          if (k == "radius_m") s.radius_m = v.cast<double>();
          else if (k == "height_m") s.height_m = v.cast<double>();
          else if (k == "base_height_m") s.base_height_m = v.cast<double>();
          else if (k == "texture_width_px") s.texture_width_px = v.cast<int>();
          else if (k == "texture_height_px") s.texture_height_px = v.cast<int>();
          else if (k == "fine_periods") s.fine_periods = v.cast<int>();
          else if (k == "edge_margin") s.edge_margin = v.cast<double>();
          else if (k == "zones") {
            // Zone heights as fractions of height_m (the sidecar's "zones"; "rings" ignored).
            for (auto z : v.cast<py::dict>()) {
              const std::string zk = py::str(z.first);
              if (zk == "rings") continue;
              const auto& fields = MarkSpec::zone_fields();
              const auto f = std::find_if(fields.begin(), fields.end(), [&](const auto& x) { return zk == x.name; });
              if (f == fields.end()) throw py::type_error("MarkSpec: zones: unknown zone '" + zk + "'");
              s.*(f->field) = z.second.cast<double>();
            }
          }
          else throw py::type_error("MarkSpec: unknown argument '" + k + "'");
        }
        s.validate();
        return s;
      }))
      .def_static("from_json", &MarkSpec::from_json, py::arg("path"))
      .def_readwrite("radius_m", &MarkSpec::radius_m)
      .def_readwrite("height_m", &MarkSpec::height_m)
      .def_readwrite("base_height_m", &MarkSpec::base_height_m)
      .def_readwrite("texture_width_px", &MarkSpec::texture_width_px)
      .def_readwrite("texture_height_px", &MarkSpec::texture_height_px)
      .def_readwrite("fine_periods", &MarkSpec::fine_periods)
      .def_readwrite("edge_margin", &MarkSpec::edge_margin)
      .def_property(
          "azimuth_design", [](const MarkSpec& s) { return design_name(s.azimuth_design); },
          [](MarkSpec& s, const std::string& d) { s.azimuth_design = parse_azimuth_design(d); })
      .def_property_readonly("zones", [](const MarkSpec& s) {
        py::dict z;
        for (const auto& f : MarkSpec::zone_fields()) {
          z[f.name] = s.*(f.field);
          if (std::string(f.name) == "ring") z["rings"] = MarkSpec::kRings;
        }
        return z;
      })
      .def_property_readonly("top_bgr", [](const MarkSpec& s) { return s.top_bgr; })
      .def_property_readonly("bottom_bgr", [](const MarkSpec& s) { return s.bottom_bgr; })
      .def_property_readonly_static("max_id", [](py::object) { return MarkSpec::kMaxId; })
      .def("validate", &MarkSpec::validate)
      .def("coarse_fraction", [](const MarkSpec& s, double a) { return coarse_fraction(s, a); })
      .def("fine_fraction", [](const MarkSpec& s, double a) { return fine_fraction(s, a); })
      .def("__repr__", [](const MarkSpec& s) {
        std::ostringstream os;
        os << "MarkSpec(radius_m=" << s.radius_m << ", height_m=" << s.height_m
           << ", base_height_m=" << s.base_height_m << ", texture=" << s.texture_width_px << "x"
           << s.texture_height_px << ", azimuth_design='" << design_name(s.azimuth_design) << "')";
        return os.str();
      });

  m.def("mark_rings", [](int id) {
    const auto r = mark_rings(id);
    return std::vector<int>(r.begin(), r.end());
  }, py::arg("id"), "Ring colours of mark `id`, top to bottom (1 = black).");
  m.def("mark_decode_rings", [](const std::vector<int>& bits) {
    if (bits.size() != MarkSpec::kRings) throw Error("rings: expected 13 values");
    std::array<uint8_t, MarkSpec::kRings> r{};
    for (size_t i = 0; i < bits.size(); ++i) r[i] = bits[i] ? 1 : 0;
    return mark_decode_rings(r);
  }, py::arg("rings"));
  m.def("mark_texture", [](const MarkSpec& s, int id) {
    cv::Mat tex = render_mark_texture(s, id);
    py::array_t<uint8_t> out({tex.rows, tex.cols, 3});
    std::memcpy(out.mutable_data(), tex.data, tex.total() * 3);
    return out;
  }, py::arg("spec"), py::arg("id"), "The unwrapped texture (H x W x 3 BGR uint8) of mark `id`.");

  py::class_<Detection>(m, "Detection")
      .def_readonly("id", &Detection::id)
      .def_readonly("distance", &Detection::distance)
      .def_readonly("bearing", &Detection::bearing)
      .def_readonly("azimuth", &Detection::azimuth)
      .def_readonly("quality", &Detection::quality)
      .def_readonly("azimuth_margin", &Detection::azimuth_margin)
      .def_property_readonly("box", [](const Detection& d) {
        return py::make_tuple(d.box.x, d.box.y, d.box.width, d.box.height);
      })
      .def("__repr__", [](const Detection& d) {
        std::ostringstream os;
        os << "Detection(id=" << d.id << ", distance=" << d.distance << ", bearing=" << d.bearing
           << ", azimuth=" << d.azimuth << ", box=(" << d.box.x << ", " << d.box.y << ", "
           << d.box.width << ", " << d.box.height << "), quality=" << d.quality
           << ", azimuth_margin=" << d.azimuth_margin << ")";
        return os.str();
      });

  py::class_<DetectorParameters> params(m, "DetectorParameters",
      "The detector's public parameters (docs/mark.md, \"Parameters\"); keyword arguments set\n"
      "fields. Validated when a MarkDetector is built (ValueError naming the field).");
  params.def(py::init([](py::kwargs kw) {
            DetectorParameters p;
            py::object o = py::cast(p);
            for (auto item : kw) {
              const std::string key = py::str(item.first);
              const auto& names = DetectorParameters::field_names();
              if (std::find(names.begin(), names.end(), key) == names.end())
                throw py::type_error("DetectorParameters: unknown parameter '" + key + "'");
              o.attr(key.c_str()) = item.second;
            }
            return o.cast<DetectorParameters>();
          }))
      .def_readwrite("min_chroma", &DetectorParameters::min_chroma, "[grey levels 0-255] a zone pixel's saturation")
      .def_readwrite("min_dominance", &DetectorParameters::min_dominance, "[0, 1] the zone channel's lead, of the chroma")
      .def_readwrite("min_height_px", &DetectorParameters::min_height_px, "[px] smallest mark height")
      .def_readwrite("min_id_margin", &DetectorParameters::min_id_margin, "[-] best vs second codeword")
      .def_readwrite("max_id_rms", &DetectorParameters::max_id_rms, "[-] largest codeword misfit")
      .def_readwrite("min_ring_px", &DetectorParameters::min_ring_px, "[px] smallest ring pitch decoded")
      .def_readwrite("max_width_mismatch", &DetectorParameters::max_width_mismatch, "[-] width vs height distance")
      .def_readwrite("min_azimuth_inliers", &DetectorParameters::min_azimuth_inliers, "[0, 1] azimuth fit inliers")
      .def("validate", [](const DetectorParameters& p) { p.validate(); }, "ValueError naming the first bad field.")
      .def("to_yaml", &DetectorParameters::to_yaml)
      .def_static("from_yaml", &DetectorParameters::from_yaml, py::arg("text"),
                  "Parameters from `name: value` lines; unknown keys and bad values raise ValueError.")
      .def("to_dict", [](const DetectorParameters& p) {
        py::dict d;
        py::object o = py::cast(p);
        for (const std::string& n : DetectorParameters::field_names()) d[n.c_str()] = o.attr(n.c_str());
        return d;
      })
      .def_static("from_dict", [](const py::dict& d) {
        DetectorParameters p;
        py::object o = py::cast(p);
        const auto& names = DetectorParameters::field_names();
        for (auto item : d) {
          const std::string key = py::str(item.first);
          if (std::find(names.begin(), names.end(), key) == names.end())
            throw py::value_error("DetectorParameters: " + key + ": unknown parameter");
          try {
            o.attr(key.c_str()) = item.second;
          } catch (const py::error_already_set&) {
            throw py::value_error("DetectorParameters: " + key + ": expected a number, got " +
                                  std::string(py::repr(item.second)));
          }
        }
        DetectorParameters out = o.cast<DetectorParameters>();
        out.validate();
        return out;
      }, py::arg("d"), "Parameters from a dict (missing keys keep their defaults); validated.")
      .def("__eq__", [](const DetectorParameters& a, const DetectorParameters& b) { return a.to_yaml() == b.to_yaml(); })
      .def("__repr__", [](const DetectorParameters& p) {
        std::string r = "DetectorParameters(";
        py::object o = py::cast(p);
        bool first = true;
        for (const std::string& n : DetectorParameters::field_names()) {
          r += (first ? "" : ", ") + n + "=" + std::string(py::repr(o.attr(n.c_str())));
          first = false;
        }
        return r + ")";
      })
      .def(py::pickle([](const DetectorParameters& p) { return p.to_yaml(); },
                      [](const std::string& y) { return DetectorParameters::from_yaml(y); }));
  m.attr("DetectorConfig") = params;  // its name before DetectorParameters: old scripts keep working

  py::enum_<Rejection> rej(m, "Rejection", "Why the detector turned a candidate down (docs/mark.md).");
  for (int i = 0; i < kRejectionCount; ++i) rej.value(to_string(static_cast<Rejection>(i)), static_cast<Rejection>(i));

  py::class_<LockedDetector>(m, "MarkDetector",
                             "Finds identity marks in raw BGR images. Safe to share between threads:\n"
                             "detect() calls on one detector run one at a time (each detector has one\n"
                             "set of scratch buffers); use one detector per thread to run in parallel.")
      .def(py::init([](const Camera& c, const MarkSpec& s, py::object params) {
             DetectorParameters k;
             if (py::isinstance<py::dict>(params)) {
               k = py::module_::import("formation_cpp").attr("DetectorParameters").attr("from_dict")(params).cast<DetectorParameters>();
             } else if (!params.is_none()) {
               k = params.cast<DetectorParameters>();
             }
             return std::unique_ptr<LockedDetector>(new LockedDetector{MarkDetector(c, s, k), {}, {}});
           }),
           py::arg("camera"), py::arg("spec"), py::arg("parameters") = py::none(),
           "parameters: a DetectorParameters or a dict of its fields (None: the defaults).")
      .def("detect",
           [](LockedDetector& d, const py::array& image) {
             cv::Mat view = view_bgr(image);
             std::vector<Detection> out;
             {
               py::gil_scoped_release release;
               // Released before the GIL is taken back: a thread that holds the GIL never
               // waits for a thread that waits for the GIL.
               std::lock_guard<std::mutex> lock(d.mu);
               d.det.detect(view, out);
             }
             return out;
           },
           py::arg("image"),
           "Detections in an H x W x 3 uint8 BGR image (C-contiguous; not copied: do not\n"
           "write to it while detect() runs).")
      // The getters take the lock too (they read what a running detect() writes) and
      // return copies, so that Python cannot change the camera or the spec a detector
      // sized its buffers for (a `det.camera.width = ...` would have written into it).
      .def_property_readonly("last_time", [](LockedDetector& d) {
             py::gil_scoped_release release;
             std::lock_guard<std::mutex> lock(d.mu);
             return d.det.last_time();
           }, "[s] time of the last detect()")
      .def_property_readonly("reject_counts", [](LockedDetector& d) {
             RejectionCounts r;
             {
               py::gil_scoped_release release;
               std::lock_guard<std::mutex> lock(d.mu);
               r = d.det.reject_counts();
             }
             py::dict out;
             for (int i = 0; i < kRejectionCount; ++i) out[to_string(static_cast<Rejection>(i))] = r.n[i];
             return out;
           }, "Candidates rejected per reason since construction: {Rejection name: count}.")
      .def_property_readonly("last_stage_times", [](LockedDetector& d) {
             std::array<double, kStageCount> t;
             {
               py::gil_scoped_release release;
               std::lock_guard<std::mutex> lock(d.mu);
               t = d.det.last_stage_times();
             }
             py::dict out;
             for (int i = 0; i < kStageCount; ++i) out[to_string(static_cast<Stage>(i))] = t[i];
             return out;
           }, "[s] per stage of the last detect(): {stage name: time}; they sum to about last_time.")
      .def_property("debug_dir",
           [](LockedDetector& d) -> py::object {
             if (d.debug_dir.empty()) return py::none();
             return py::str(d.debug_dir);
           },
           [](LockedDetector& d, py::object dir) {
             std::shared_ptr<DetectorDebug> sink;
             std::string path;
             if (!dir.is_none()) {
               path = py::str(py::module_::import("os").attr("fspath")(dir));
               sink = debug_to_directory(path);
             }
             py::gil_scoped_release release;
             std::lock_guard<std::mutex> lock(d.mu);
             d.det.set_debug(std::move(sink));
             d.debug_dir = path;
           },
           "None (default: off) or a directory: each detect() then writes frame_NNNNNN.txt (per-stage\n"
           "text) and per-stage images (the colour masks as .pgm) there.")
      .def_property_readonly("parameters", [](LockedDetector& d) {
             py::gil_scoped_release release;
             std::lock_guard<std::mutex> lock(d.mu);
             return d.det.parameters();
           }, "A copy of the detector's parameters.")
      .def_property_readonly("camera", [](LockedDetector& d) {
             py::gil_scoped_release release;
             std::lock_guard<std::mutex> lock(d.mu);
             return d.det.camera();
           }, "A copy of the detector's camera (changing it does not change the detector).")
      .def_property_readonly("spec", [](LockedDetector& d) {
             py::gil_scoped_release release;
             std::lock_guard<std::mutex> lock(d.mu);
             return d.det.spec();
           }, "A copy of the detector's mark spec.");
}
