// Camera model: distortion round trip, YAML readers and their error messages.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "formation/camera.hpp"
#include "formation/types.hpp"

using namespace formation;

namespace {
std::string write(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}
}  // namespace

TEST(Camera, DistortionRoundTrip) {
  Camera c;
  c.dist = {-0.25, 0.08, 0.001, -0.0005, 0.0};
  for (double x = -0.6; x <= 0.6; x += 0.1)
    for (double y = -0.45; y <= 0.45; y += 0.09) {
      double u, v, xx, yy;
      c.project_normalized(x, y, &u, &v);
      c.undistort_pixel(u, v, &xx, &yy);
      EXPECT_NEAR(xx, x, 1e-9);
      EXPECT_NEAR(yy, y, 1e-9);
    }
}

TEST(Camera, ReadsRosCameraInfo) {
  const auto p = write("ros.yaml",
                       "image_width: 640\nimage_height: 480\ncamera_name: cam\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                       "  data: [520.5, 0, 321.0, 0, 521.5, 241.0, 0, 0, 1]\ndistortion_model: plumb_bob\n"
                       "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.1, 0.02, 0.001, 0.002, 0]\n");
  const Camera c = Camera::from_yaml(p);
  EXPECT_EQ(c.width, 640);
  EXPECT_DOUBLE_EQ(c.fx, 520.5);
  EXPECT_DOUBLE_EQ(c.cy, 241.0);
  EXPECT_DOUBLE_EQ(c.dist[3], 0.002);
}

TEST(Camera, ReadsOpenCvFileStorage) {
  const auto p = write("cv.yaml",
                       "%YAML:1.0\n---\nimage_width: 800\nimage_height: 600\ncamera_matrix: !!opencv-matrix\n"
                       "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 600., 0., 399.5, 0., 601., 299.5, 0., 0., 1. ]\n"
                       "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                       "   data: [ -0.2, 0.05, 0., 0., 0.01 ]\n");
  const Camera c = Camera::from_yaml(p);
  EXPECT_EQ(c.height, 600);
  EXPECT_DOUBLE_EQ(c.fy, 601.0);
  EXPECT_DOUBLE_EQ(c.dist[4], 0.01);
}

TEST(Camera, ErrorsNameTheFileAndKey) {
  const auto p = write("bad.yaml", "image_width: 640\nimage_height: 480\n");
  try {
    Camera::from_yaml(p);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml: camera_matrix"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Camera::from_yaml("/nonexistent/cam.yaml"), Error);
  Camera c;
  c.fx = -1;
  EXPECT_THROW(c.validate(), Error);
}
