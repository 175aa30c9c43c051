// nodes/registration/rigid.hpp — small rigid-motion helpers shared by the registration code,
// its tests and benchmarks: rotations from axis-angle, the rotation angle of a rigid transform,
// orthonormality checks and the residual between two rigid transforms.
//
// Header-only and free of OpenCV and DCMTK, so any test or bench may include it.
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/math/linalg.hpp"

namespace cathflow::registration {

inline constexpr double kDegToRad = std::numbers::pi / 180.0;
inline constexpr double kRadToDeg = 180.0 / std::numbers::pi;

/// Rotation by `angle_rad` about the unit axis `axis` (right-hand rule), as a 4x4 with no
/// translation (Rodrigues' formula). A zero axis gives the identity.
inline Mat4 rotation_axis_angle(const Vec3& axis, double angle_rad) {
  const Vec3 k = normalized(axis);
  if (norm(k) == 0.0) return Mat4::identity();
  const double c = std::cos(angle_rad), s = std::sin(angle_rad), t = 1.0 - c;
  Mat4 r;
  r(0, 0) = c + k.x * k.x * t;
  r(0, 1) = k.x * k.y * t - k.z * s;
  r(0, 2) = k.x * k.z * t + k.y * s;
  r(1, 0) = k.y * k.x * t + k.z * s;
  r(1, 1) = c + k.y * k.y * t;
  r(1, 2) = k.y * k.z * t - k.x * s;
  r(2, 0) = k.z * k.x * t - k.y * s;
  r(2, 1) = k.z * k.y * t + k.x * s;
  r(2, 2) = c + k.z * k.z * t;
  return r;
}

/// Rotation about the x, y, z axes (degrees) applied in that order: Rz * Ry * Rx.
inline Mat4 rotation_xyz_deg(const Vec3& deg) {
  return rotation_axis_angle({0, 0, 1}, deg.z * kDegToRad) *
         rotation_axis_angle({0, 1, 0}, deg.y * kDegToRad) *
         rotation_axis_angle({1, 0, 0}, deg.x * kDegToRad);
}

/// A rigid transform that rotates by `rotation` about `centre` and then translates by `shift`.
inline Mat4 rigid_about(const Mat4& rotation, const Vec3& centre, const Vec3& shift) {
  return Mat4::translation(centre + shift) * rotation * Mat4::translation(-centre);
}

/// Rotation angle (radians, 0..pi) of the 3x3 part of a rigid transform.
inline double rotation_angle_rad(const Mat4& m) {
  const double tr = m(0, 0) + m(1, 1) + m(2, 2);
  return std::acos(std::clamp((tr - 1.0) / 2.0, -1.0, 1.0));
}

/// Largest deviation of the 3x3 part from an orthonormal matrix with determinant +1 (|R^T R - I|
/// element-wise max, plus |det - 1|), and whether the last row is (0, 0, 0, 1).
inline double rigidity_error(const Mat4& m) {
  double e = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += m(k, i) * m(k, j);
      e = std::max(e, std::abs(s - (i == j ? 1.0 : 0.0)));
    }
  const double det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) -
                     m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0)) +
                     m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
  e = std::max(e, std::abs(det - 1.0));
  e = std::max({e, std::abs(m(3, 0)), std::abs(m(3, 1)), std::abs(m(3, 2)), std::abs(m(3, 3) - 1)});
  return e;
}

/// The translation part of a 4x4.
inline Vec3 translation_of(const Mat4& m) {
  return {m(0, 3), m(1, 3), m(2, 3)};
}

/// Residual between two rigid transforms of the same frames: rotation angle (degrees) of
/// a^-1 * b and the distance (mm) by which they move `at` apart.
struct RigidResidual {
  double angle_deg = 0;
  double distance_mm = 0;
};
inline RigidResidual rigid_residual(const Mat4& a, const Mat4& b, const Vec3& at) {
  const Mat4 d = inverse(a) * b;
  return {rotation_angle_rad(d) * kRadToDeg, norm(a.transform_point(at) - b.transform_point(at))};
}

}  // namespace cathflow::registration
