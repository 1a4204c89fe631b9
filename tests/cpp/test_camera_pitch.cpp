// Camera pitch: project_normalized / undistort_pixel in the level frame, the pitch == 0
// fast path, rays behind the camera, validation and the YAML keys.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <string>

#include "formation/camera.hpp"
#include "formation/types.hpp"

using namespace formation;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string write(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

// The model as it was before the pitch existed (plain plumb_bob), for the bit-identity test.
void old_project(const Camera& c, double x, double y, double* u, double* v) {
  const double k1 = c.dist[0], k2 = c.dist[1], p1 = c.dist[2], p2 = c.dist[3], k3 = c.dist[4];
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
  const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
  *u = c.fx * xd + c.cx;
  *v = c.fy * yd + c.cy;
}

void old_undistort(const Camera& c, double u, double v, double* x, double* y) {
  const double xd = (u - c.cx) / c.fx, yd = (v - c.cy) / c.fy;
  double xn = xd, yn = yd;
  if (!c.is_pinhole()) {
    for (int it = 0; it < 20; ++it) {
      const double k1 = c.dist[0], k2 = c.dist[1], p1 = c.dist[2], p2 = c.dist[3], k3 = c.dist[4];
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
  *x = xn;
  *y = yn;
}

Camera distorted(double pitch_deg) {
  Camera c;
  c.fx = 530.0;
  c.fy = 528.0;
  c.cx = 321.2;
  c.cy = 238.7;
  c.dist = {-0.22, 0.06, 0.0008, -0.0006, 0.01};
  c.pitch = pitch_deg * kDeg;
  return c;
}

bool in_image(const Camera& c, double u, double v) {
  return u >= 0 && v >= 0 && u <= c.width - 1 && v <= c.height - 1;
}

}  // namespace

TEST(CameraPitch, ZeroPitchIsBitIdenticalToThePlainModel) {
  for (const Camera& c : {Camera{}, distorted(0.0)}) {
    for (double x = -0.8; x <= 0.8; x += 0.037)
      for (double y = -0.6; y <= 0.6; y += 0.029) {
        double u, v, u0, v0;
        c.project_normalized(x, y, &u, &v);
        old_project(c, x, y, &u0, &v0);
        EXPECT_EQ(u, u0);
        EXPECT_EQ(v, v0);
      }
    for (double u = -5; u <= 645; u += 13.3)
      for (double v = -5; v <= 485; v += 11.7) {
        double x, y, x0, y0;
        c.undistort_pixel(u, v, &x, &y);
        old_undistort(c, u, v, &x0, &y0);
        EXPECT_EQ(x, x0);
        EXPECT_EQ(y, y0);
      }
  }
}

TEST(CameraPitch, RoundTripsWithDistortion) {
  for (double pd : {-30.0, -10.0, 3.0, 10.0, 20.0, 45.0, 70.0}) {
    const Camera c = distorted(pd);
    int n = 0;
    // Level point -> pixel -> level point, for every level point that lands in the image.
    for (double x = -0.8; x <= 0.8; x += 0.05)
      for (double y = -1.5; y <= 1.5; y += 0.05) {
        double u, v, xx, yy;
        c.project_normalized(x, y, &u, &v);
        if (!in_image(c, u, v)) continue;
        ++n;
        c.undistort_pixel(u, v, &xx, &yy);
        EXPECT_NEAR(xx, x, 1e-9) << "pitch " << pd << " deg at (" << x << ", " << y << ")";
        EXPECT_NEAR(yy, y, 1e-9) << "pitch " << pd << " deg at (" << x << ", " << y << ")";
      }
    EXPECT_GT(n, 100) << "pitch " << pd;
    // Pixel -> level point -> pixel, over the whole image (at 70 deg down the bottom rows
    // look below and behind the camera: no level point, NaN).
    for (double u = 0; u <= 639; u += 21.3)
      for (double v = 0; v <= 479; v += 19.9) {
        double x, y, uu, vv;
        c.undistort_pixel(u, v, &x, &y);
        if (pd == 70.0 && v > 400 && std::isnan(x)) continue;  // looks backwards (see below)
        ASSERT_TRUE(std::isfinite(x) && std::isfinite(y)) << "pitch " << pd << " at " << u << ", " << v;
        c.project_normalized(x, y, &uu, &vv);
        EXPECT_NEAR(uu, u, 1e-7);
        EXPECT_NEAR(vv, v, 1e-7);
      }
  }
}

TEST(CameraPitch, MatchesAnExplicitRotationAndTheSignConvention) {
  // Pinhole, pitch 15 deg down. The real camera's axes in the level frame (x right,
  // y down, z forward horizontal): right = (1, 0, 0), down = (0, cos p, -sin p),
  // forward = (0, sin p, cos p).
  Camera c;
  c.pitch = 15.0 * kDeg;
  const double sp = std::sin(c.pitch), cp = std::cos(c.pitch);
  for (double X : {-0.7, 0.0, 0.4})
    for (double Y : {-0.5, 0.0, 0.3, 0.9}) {
      const double Z = 1.0;  // a level point (X, Y, 1)
      const double xr = X, yr = Y * cp - Z * sp, zr = Y * sp + Z * cp;
      double u, v;
      c.project_normalized(X, Y, &u, &v);
      EXPECT_NEAR(u, c.fx * xr / zr + c.cx, 1e-9);
      EXPECT_NEAR(v, c.fy * yr / zr + c.cy, 1e-9);
    }
  // Looking down: the horizon (level y = 0) is above the image centre, by fy tan(pitch).
  double u, v;
  c.project_normalized(0.0, 0.0, &u, &v);
  EXPECT_NEAR(u, c.cx, 1e-12);
  EXPECT_NEAR(v, c.cy - c.fy * std::tan(c.pitch), 1e-9);
  // And the image centre is the level point (0, tan(pitch)): below the horizon.
  double x, y;
  c.undistort_pixel(c.cx, c.cy, &x, &y);
  EXPECT_NEAR(x, 0.0, 1e-12);
  EXPECT_NEAR(y, std::tan(c.pitch), 1e-12);
  // A vertical line of the world (level x = X/Z const) is not a pixel column any more:
  // its image leans towards the vanishing point below the camera.
  double u_top, v_top, u_bot, v_bot;
  c.project_normalized(0.3, -0.2, &u_top, &v_top);
  c.project_normalized(0.3, 0.2, &u_bot, &v_bot);
  EXPECT_GT(u_top, u_bot + 1.0);
}

TEST(CameraPitch, RaysBehindTheCameraLandFarOutside) {
  Camera c = distorted(30.0);
  // Straight up (level y -> -inf): behind a camera that looks 30 deg down.
  for (double y : {-2.0, -10.0, -1e3, -1e9}) {
    double u, v;
    c.project_normalized(0.1, y, &u, &v);
    EXPECT_TRUE(std::isfinite(u) && std::isfinite(v)) << y;
    EXPECT_FALSE(in_image(c, u, v)) << y;
    if (y <= -10.0) {
      EXPECT_GT(std::abs(u - c.cx), 1e6) << y;
      EXPECT_LT(v, -1e6) << y;  // it left through the top
    }
  }
  // NaN in: far out, finite (bounds checks of any style reject it).
  double u, v;
  c.project_normalized(std::numeric_limits<double>::quiet_NaN(), 0.1, &u, &v);
  EXPECT_TRUE(std::isfinite(u) && std::isfinite(v));
  EXPECT_FALSE(in_image(c, u, v));
  c.project_normalized(0.1, std::numeric_limits<double>::quiet_NaN(), &u, &v);
  EXPECT_FALSE(in_image(c, u, v));
  // Left-going rays stay on the left, right-going on the right (one-sided checks work).
  c.project_normalized(-0.5, -1e4, &u, &v);
  EXPECT_LT(u, 0.0);
  c.project_normalized(0.5, -1e4, &u, &v);
  EXPECT_GT(u, c.width);
  // Looking up by 30 deg: straight down is behind it; it leaves through the bottom.
  c.pitch = -30.0 * kDeg;
  c.project_normalized(0.0, 1e4, &u, &v);
  EXPECT_GT(v, 1e6);
}

TEST(CameraPitch, UndistortGivesNaNForRaysBehindTheLevelCamera) {
  // At 75 deg down, the bottom rows look backwards (below and behind the camera).
  Camera c;
  c.pitch = 75.0 * kDeg;
  double x, y;
  c.undistort_pixel(c.cx, c.height - 1, &x, &y);  // y_real = 0.456 > cot(75 deg) = 0.268
  EXPECT_TRUE(std::isnan(x) && std::isnan(y));
  c.undistort_pixel(c.cx, c.cy, &x, &y);
  EXPECT_NEAR(y, std::tan(c.pitch), 1e-9);
}

TEST(CameraPitch, Validation) {
  Camera c;
  for (double p : {79.0, -79.0, 0.0, 45.0}) {
    c.pitch = p * kDeg;
    EXPECT_NO_THROW(c.validate()) << p;
  }
  for (double p : {80.0, -80.0, 95.0, 180.0}) {
    c.pitch = p * kDeg;
    try {
      c.validate();
      ADD_FAILURE() << "pitch " << p << " deg accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("Camera.pitch"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("80 deg"), std::string::npos) << e.what();
    }
  }
  for (double p : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    c.pitch = p;
    EXPECT_THROW(c.validate(), Error);
  }
}

namespace {
const char* kRos =
    "image_width: 640\nimage_height: 480\ncamera_name: cam\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
    "  data: [520.5, 0, 321.0, 0, 521.5, 241.0, 0, 0, 1]\ndistortion_model: plumb_bob\n"
    "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.1, 0.02, 0.001, 0.002, 0]\n";
const char* kCv =
    "%YAML:1.0\n---\nimage_width: 800\nimage_height: 600\ncamera_matrix: !!opencv-matrix\n"
    "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 600., 0., 399.5, 0., 601., 299.5, 0., 0., 1. ]\n"
    "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
    "   data: [ -0.2, 0.05, 0., 0., 0.01 ]\n";

std::string load_error(const std::string& path) {
  try {
    Camera::from_yaml(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(CameraPitch, YamlKeys) {
  EXPECT_EQ(Camera::from_yaml(write("p0.yaml", kRos)).pitch, 0.0);
  EXPECT_NEAR(Camera::from_yaml(write("p1.yaml", std::string(kRos) + "pitch_deg: 12.5\n")).pitch, 12.5 * kDeg, 1e-15);
  EXPECT_NEAR(Camera::from_yaml(write("p2.yaml", std::string(kRos) + "pitch_deg: -7\n")).pitch, -7 * kDeg, 1e-15);
  EXPECT_NEAR(Camera::from_yaml(write("p3.yaml", std::string(kCv) + "pitch_rad: 0.25\n")).pitch, 0.25, 1e-15);
  EXPECT_NEAR(Camera::from_yaml(write("p4.yaml", std::string(kCv) + "pitch_deg: 20.\n")).pitch, 20 * kDeg, 1e-15);

  const std::string both = write("pb.yaml", std::string(kRos) + "pitch_deg: 5\npitch_rad: 0.1\n");
  EXPECT_EQ(load_error(both), both + ": pitch_deg: give pitch_deg or pitch_rad, not both");
  const std::string far = write("pf.yaml", std::string(kRos) + "pitch_deg: 95\n");
  EXPECT_EQ(load_error(far), far + ": pitch_deg: must be finite and within (-80, 80) degrees, got 95");
  const std::string txt = write("pt.yaml", std::string(kCv) + "pitch_deg: down\n");
  EXPECT_EQ(load_error(txt), txt + ": pitch_deg: expected a number (degrees, positive looks down)");
  const std::string rad = write("pr.yaml", std::string(kCv) + "pitch_rad: 1.5\n");
  EXPECT_NE(load_error(rad).find(rad + ": pitch_rad: must be finite"), std::string::npos) << load_error(rad);
}
