// cathflow/core/types/geometry.hpp — frames, transforms, projections and poses
// (port types `Transform`, `Projection`, `Pose`).
//
// A Transform maps points from frame `from` to frame `to` (e.g. "mri_image" -> "patient" ->
// "mr_table" -> "xray_table" -> "carm" -> "detector"). Composing transforms whose frames do not
// chain is an error naming both frames.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "core/math/linalg.hpp"

namespace cathflow {

struct Transform {
  Mat4 matrix = Mat4::identity();
  std::string from;
  std::string to;

  Vec3 apply(const Vec3& p) const { return matrix.transform_point(p); }
  Transform inverse() const;
};

/// second ∘ first: maps first.from -> second.to. Throws std::invalid_argument when
/// first.to != second.from, naming both frames.
Transform compose(const Transform& first, const Transform& second);

/// A 3x4 projection from frame `from` to detector pixel coordinates (u right, v down, pixel
/// centres at integer coordinates, (0,0) the centre of the first pixel).
struct Projection {
  std::array<double, 12> P{};  // row-major 3x4
  std::string from = "patient";
  int width = 0, height = 0;                    // pixels
  std::array<double, 2> pixel_spacing{1, 1};    // mm per pixel at the detector (u, v)
  std::array<double, 2> principal_point{0, 0};  // pixels
  double source_to_image_mm = 0;
  double source_to_isocentre_mm = 0;

  /// Pixel coordinates of a point; `depth` (optional) receives the homogeneous w (> 0 in front).
  std::array<double, 2> project(const Vec3& p, double* depth = nullptr) const;
};

/// Applies a rigid transform before a projection: result maps t.from to pixels.
Projection compose(const Transform& t, const Projection& p);

/// A tracked pose at a time: a transform plus whether the tracker currently sees the target.
struct Pose {
  Transform transform;
  bool valid = true;
  std::int64_t timestamp_ns = 0;
  std::string tool;  // e.g. "xray_table", "carm"
};

}  // namespace cathflow
