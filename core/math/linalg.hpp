// cathflow/core/math/linalg.hpp — the small fixed-size linear algebra every module shares.
//
// Vec3 and Mat4 are plain value types (double precision, row-major). Geometry in cathflow is in
// millimetres in DICOM patient coordinates (LPS) unless a frame name says otherwise; these types
// carry no frame themselves — Transform (core/types/geometry.hpp) does.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>

namespace cathflow {

struct Vec3 {
  double x = 0, y = 0, z = 0;

  constexpr double& operator[](std::size_t i) { return i == 0 ? x : (i == 1 ? y : z); }
  constexpr double operator[](std::size_t i) const { return i == 0 ? x : (i == 1 ? y : z); }
  constexpr Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  constexpr Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  constexpr Vec3 operator-() const { return {-x, -y, -z}; }
  constexpr Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
  constexpr Vec3 operator/(double s) const { return {x / s, y / s, z / s}; }
  constexpr Vec3& operator+=(const Vec3& o) {
    x += o.x;
    y += o.y;
    z += o.z;
    return *this;
  }
  constexpr Vec3& operator-=(const Vec3& o) {
    x -= o.x;
    y -= o.y;
    z -= o.z;
    return *this;
  }
  constexpr Vec3& operator*=(double s) {
    x *= s;
    y *= s;
    z *= s;
    return *this;
  }
  constexpr bool operator==(const Vec3&) const = default;
};

constexpr Vec3 operator*(double s, const Vec3& v) {
  return v * s;
}
constexpr double dot(const Vec3& a, const Vec3& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
constexpr Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(const Vec3& v) {
  return std::sqrt(dot(v, v));
}
inline Vec3 normalized(const Vec3& v) {
  const double n = norm(v);
  return n > 0 ? v / n : v;
}

/// 4x4 homogeneous matrix, row-major: m[r * 4 + c].
struct Mat4 {
  std::array<double, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

  static constexpr Mat4 identity() { return Mat4{}; }
  static Mat4 translation(const Vec3& t) {
    Mat4 r;
    r(0, 3) = t.x;
    r(1, 3) = t.y;
    r(2, 3) = t.z;
    return r;
  }
  /// Columns are the images of the unit axes; `origin` is the image of 0.
  static Mat4 from_axes(const Vec3& cx, const Vec3& cy, const Vec3& cz, const Vec3& origin) {
    Mat4 r;
    for (int i = 0; i < 3; ++i) {
      r(i, 0) = cx[i];
      r(i, 1) = cy[i];
      r(i, 2) = cz[i];
      r(i, 3) = origin[i];
    }
    return r;
  }

  constexpr double& operator()(int r, int c) { return m[r * 4 + c]; }
  constexpr double operator()(int r, int c) const { return m[r * 4 + c]; }

  Mat4 operator*(const Mat4& o) const {
    Mat4 r;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        double s = 0;
        for (int k = 0; k < 4; ++k) s += (*this)(i, k) * o(k, j);
        r(i, j) = s;
      }
    return r;
  }
  /// Applies to a point (w = 1), dividing by w when the last row is not (0,0,0,1).
  Vec3 transform_point(const Vec3& p) const {
    const double x = m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3];
    const double y = m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7];
    const double z = m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11];
    const double w = m[12] * p.x + m[13] * p.y + m[14] * p.z + m[15];
    return (w == 1.0 || w == 0.0) ? Vec3{x, y, z} : Vec3{x / w, y / w, z / w};
  }
  /// Applies to a direction (w = 0).
  Vec3 transform_vector(const Vec3& v) const {
    return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[4] * v.x + m[5] * v.y + m[6] * v.z,
            m[8] * v.x + m[9] * v.y + m[10] * v.z};
  }
  constexpr bool operator==(const Mat4&) const = default;
};

/// General 4x4 inverse (Gauss-Jordan with partial pivoting). Returns false when singular.
bool invert(const Mat4& a, Mat4& out);
/// Inverse; throws std::domain_error when singular.
Mat4 inverse(const Mat4& a);
/// Largest absolute element difference.
double max_abs_diff(const Mat4& a, const Mat4& b);

}  // namespace cathflow
