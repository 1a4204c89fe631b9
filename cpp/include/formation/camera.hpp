#pragma once
//! @file camera.hpp
//! Pinhole camera with OpenCV's plumb_bob distortion (k1, k2, p1, p2, k3).
//! Pixel coordinates follow OpenCV: the centre of pixel (0, 0) is at (0, 0).
//! The detector works on raw (distorted) images with K and D (not P) of camera_info.
//!
//! Pitch. `pitch` is the tilt of the optical axis below the horizontal (positive looks
//! down; no roll). The normalised coordinates that project_normalized() takes and
//! undistort_pixel() returns are then those of the LEVEL camera: a virtual camera with the
//! same optical centre whose optical axis is horizontal (x_n right, y_n down, z forward
//! and horizontal), so a vertical line of the world is x_n = const whatever the pitch.
//! A level ray (x, y, 1) is, in the real camera's frame (rotation about the camera's x
//! axis by +pitch):
//!   x_c = x,   y_c = y cos(pitch) - sin(pitch),   z_c = y sin(pitch) + cos(pitch),
//! so a camera pitched down sees the horizon (y = 0) above its image centre, and its
//! optical axis is the level point (0, tan(pitch)). With pitch == 0 both functions are
//! exactly the plain pinhole + distortion model (no rotation is computed).

#include <array>
#include <cmath>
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
  double pitch = 0;  //!< [rad] tilt of the optical axis below the horizontal (positive looks down)

  //! Largest accepted |pitch| [rad] (80 deg; validate() rejects |pitch| >= this).
  static constexpr double kMaxPitch = 80.0 * 3.14159265358979323846 / 180.0;
  //! [px] offset from the principal point of the pixel that project_normalized() returns
  //! for a ray behind (or grazing) the real camera: far outside any image, finite.
  static constexpr double kFarPixel = 1e7;

  //! Throws formation::Error naming the first invalid field.
  void validate() const;

  //! Loads a ROS camera_info YAML (camera_calibration's output: image_width,
  //! camera_matrix.data, distortion_coefficients.data) or an OpenCV FileStorage YAML
  //! (`%YAML:1.0` header, camera_matrix / distortion_coefficients as opencv-matrix,
  //! image_width / image_height). Both may carry an optional top-level `pitch_deg` or
  //! `pitch_rad` (the camera's pitch, positive looks down; not both). Throws
  //! formation::Error "path: key: problem".
  static Camera from_yaml(const std::string& path);

  //! Distorted pixel of the normalised (undistorted) image point (x, y) = (X/Z, Y/Z) of
  //! the level camera (the real camera's when pitch == 0). A ray behind or grazing the
  //! real camera (or a NaN input) gives u = cx +- kFarPixel, v = cy +- kFarPixel (signs
  //! of the ray's direction): finite and outside the image, never a wrong in-image pixel.
  void project_normalized(double x, double y, double* u, double* v) const noexcept;
  //! Normalised undistorted point, in the level camera, of a raw pixel (iterative inverse
  //! of the distortion, then the pitch rotation). NaN when the pixel's ray does not point
  //! forward of the level camera (only possible at steep pitches).
  void undistort_pixel(double u, double v, double* x, double* y) const noexcept;
  //! True when all distortion coefficients are zero.
  bool is_pinhole() const noexcept;
};

// Inline: the detector calls it ~10^4 times per frame, from its innermost loops.
inline void Camera::project_normalized(double x, double y, double* u, double* v) const noexcept {
  if (pitch != 0.0) {
    // Level ray (x, y, 1) into the real camera's frame (rotation about x by +pitch).
    const double s = std::sin(pitch), c = std::cos(pitch);
    const double yc = y * c - s, zc = y * s + c;
    // Behind or grazing the real camera (or NaN): far outside the image, in the ray's
    // direction. 1e-6: beyond 89.9999 deg off the axis, where no lens model holds.
    if (!(zc > 1e-6 * (1.0 + std::abs(x) + std::abs(y)))) {
      *u = cx + (x >= 0 ? kFarPixel : -kFarPixel);
      *v = cy + (yc >= 0 ? kFarPixel : -kFarPixel);
      return;
    }
    x /= zc;
    y = yc / zc;
  }
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
  const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
  *u = fx * xd + cx;
  *v = fy * yd + cy;
}

}  // namespace formation
