// Camera model and its YAML readers (ROS camera_info and OpenCV FileStorage).
#include "formation/camera.hpp"

#include <cmath>
#include <limits>
#include <sstream>

#include <opencv2/core.hpp>

#include "file_storage.hpp"
#include "formation/types.hpp"

namespace formation {

void Camera::validate() const {
  auto bad = [](const char* key, const char* what) { throw Error(std::string("Camera.") + key + ": " + what); };
  if (!(std::isfinite(fx) && fx > 0)) bad("fx", "must be a positive number of pixels");
  if (!(std::isfinite(fy) && fy > 0)) bad("fy", "must be a positive number of pixels");
  if (!std::isfinite(cx)) bad("cx", "must be finite");
  if (!std::isfinite(cy)) bad("cy", "must be finite");
  if (width <= 0 || width > 20000) bad("width", "must be 1..20000");
  if (height <= 0 || height > 20000) bad("height", "must be 1..20000");
  for (double d : dist)
    if (!std::isfinite(d) || std::abs(d) > 100) bad("dist", "coefficients must be finite (|d| <= 100)");
  if (!(std::isfinite(pitch) && std::abs(pitch) < kMaxPitch)) {
    std::ostringstream os;
    os << "must be finite with |pitch| < 80 deg (1.396 rad), got " << pitch << " rad";
    bad("pitch", os.str().c_str());
  }
}

bool Camera::is_pinhole() const noexcept {
  for (double d : dist)
    if (d != 0.0) return false;
  return true;
}

void Camera::undistort_pixel(double u, double v, double* x, double* y) const noexcept {
  const double xd = (u - cx) / fx, yd = (v - cy) / fy;
  double xn = xd, yn = yd;
  if (!is_pinhole()) {
    // Fixed-point iteration as cv::undistortPoints, then Newton-free polishing.
    for (int it = 0; it < 20; ++it) {
      const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
      const double r2 = xn * xn + yn * yn;
      const double icdist = 1.0 / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)));
      const double dx = 2.0 * p1 * xn * yn + p2 * (r2 + 2.0 * xn * xn);
      const double dy = p1 * (r2 + 2.0 * yn * yn) + 2.0 * p2 * xn * yn;
      const double nx = (xd - dx) * icdist, ny = (yd - dy) * icdist;
      const bool done = std::abs(nx - xn) < 1e-12 && std::abs(ny - yn) < 1e-12;
      xn = nx;
      yn = ny;
      if (done) break;
    }
  }
  if (pitch != 0.0) {
    // Real ray (xn, yn, 1) into the level frame (rotation about x by -pitch).
    const double s = std::sin(pitch), c = std::cos(pitch);
    const double yl = yn * c + s, zl = c - yn * s;
    if (!(zl > 0)) {
      *x = *y = std::numeric_limits<double>::quiet_NaN();
      return;
    }
    xn /= zl;
    yn = yl / zl;
  }
  *x = xn;
  *y = yn;
}

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw Error(path + ": " + what);
}

std::vector<double> read_matrix(const cv::FileNode& node, const std::string& path,
                                const std::string& key) {
  if (node.empty()) fail(path, key + ": missing");
  std::vector<double> out;
  cv::FileNode data = node.isMap() ? node["data"] : node;
  if (node.isMap() && data.empty()) fail(path, key + ".data: missing");
  if (!data.isSeq()) fail(path, key + ": expected a list of numbers");
  for (auto it = data.begin(); it != data.end(); ++it) {
    if (!(*it).isReal() && !(*it).isInt()) fail(path, key + ": expected numbers");
    out.push_back(static_cast<double>(*it));
  }
  return out;
}

//! Optional camera pitch: `pitch_deg` or `pitch_rad` (not both), in radians; 0 if absent.
double read_pitch(const cv::FileStorage& fs, const std::string& path) {
  const cv::FileNode nd = fs["pitch_deg"], nr = fs["pitch_rad"];
  if (!nd.empty() && !nr.empty()) fail(path, "pitch_deg: give pitch_deg or pitch_rad, not both");
  if (nd.empty() && nr.empty()) return 0.0;
  const bool deg = !nd.empty();
  const std::string key = deg ? "pitch_deg" : "pitch_rad";
  const cv::FileNode& n = deg ? nd : nr;
  if (!n.isInt() && !n.isReal())
    fail(path, key + ": expected a number (" + (deg ? "degrees" : "radians") + ", positive looks down)");
  const double v = static_cast<double>(n);
  const double limit = deg ? 80.0 : Camera::kMaxPitch;
  if (!(std::isfinite(v) && std::abs(v) < limit)) {
    std::ostringstream os;
    os << key << ": must be finite and within (-" << (deg ? "80" : "1.396") << ", "
       << (deg ? "80" : "1.396") << ") " << (deg ? "degrees" : "radians") << ", got " << v;
    fail(path, os.str());
  }
  return deg ? v * 3.14159265358979323846 / 180.0 : v;
}

int read_int(const cv::FileStorage& fs, const char* key, const std::string& path) {
  cv::FileNode n = fs[key];
  if (n.empty()) fail(path, std::string(key) + ": missing");
  if (!n.isInt() && !n.isReal()) fail(path, std::string(key) + ": expected an integer");
  return static_cast<int>(static_cast<double>(n));
}

}  // namespace

Camera Camera::from_yaml(const std::string& path) {
  const cv::FileStorage fs = detail::open_file_storage(path, detail::StorageFormat::Yaml);
  Camera c;
  c.width = read_int(fs, "image_width", path);
  c.height = read_int(fs, "image_height", path);
  const auto K = read_matrix(fs["camera_matrix"], path, "camera_matrix");
  if (K.size() != 9) fail(path, "camera_matrix: expected 9 numbers (3 x 3)");
  c.fx = K[0];
  c.fy = K[4];
  c.cx = K[2];
  c.cy = K[5];
  if (K[1] != 0.0) fail(path, "camera_matrix: skew must be 0");
  cv::FileNode model = fs["distortion_model"];
  if (!model.empty()) {
    const std::string m = static_cast<std::string>(model);
    if (m != "plumb_bob" && m != "rational_polynomial")
      fail(path, "distortion_model: only plumb_bob is supported, got \"" + m + "\"");
  }
  cv::FileNode dn = fs["distortion_coefficients"];
  if (!dn.empty()) {
    const auto D = read_matrix(dn, path, "distortion_coefficients");
    if (D.size() < 4) fail(path, "distortion_coefficients: expected 4 or 5 numbers");
    if (D.size() > 5)
      for (size_t i = 5; i < D.size(); ++i)
        if (D[i] != 0.0) fail(path, "distortion_coefficients: only plumb_bob (5) is supported");
    for (size_t i = 0; i < 5 && i < D.size(); ++i) c.dist[i] = D[i];
  }
  c.pitch = read_pitch(fs, path);
  try {
    c.validate();
  } catch (const Error& e) {
    fail(path, e.what());
  }
  return c;
}

}  // namespace formation
