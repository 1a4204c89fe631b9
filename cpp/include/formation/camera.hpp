#pragma once
//! @file camera.hpp
//! Pinhole camera with OpenCV's plumb_bob distortion (k1, k2, p1, p2, k3).
//! Pixel coordinates follow OpenCV: the centre of pixel (0, 0) is at (0, 0).
//! The detector works on raw (distorted) images with K and D (not P) of camera_info.

#include <array>
#include <string>

namespace formation {

struct Camera {
  double fx = 525.0;  //!< [px] focal length along x
  double fy = 525.0;  //!< [px] focal length along y
  double cx = 319.5;  //!< [px] principal point x
  double cy = 239.5;  //!< [px] principal point y
  int width = 640;    //!< [px] image width
  int height = 480;   //!< [px] image height
  std::array<double, 5> dist{{0, 0, 0, 0, 0}};  //!< plumb_bob k1, k2, p1, p2, k3 [-]

  //! Throws formation::Error naming the first invalid field.
  void validate() const;

  //! Loads a ROS camera_info YAML (camera_calibration's output: image_width,
  //! camera_matrix.data, distortion_coefficients.data) or an OpenCV FileStorage YAML
  //! (`%YAML:1.0` header, camera_matrix / distortion_coefficients as opencv-matrix,
  //! image_width / image_height). Throws formation::Error "path: key: problem".
  static Camera from_yaml(const std::string& path);

  //! Distorted pixel of the normalised (undistorted) image point (x, y) = (X/Z, Y/Z).
  void project_normalized(double x, double y, double* u, double* v) const noexcept;
  //! Normalised undistorted point of a raw pixel (iterative inverse, 5 + converged steps).
  void undistort_pixel(double u, double v, double* x, double* y) const noexcept;
  //! True when all distortion coefficients are zero.
  bool is_pinhole() const noexcept;
};

}  // namespace formation
