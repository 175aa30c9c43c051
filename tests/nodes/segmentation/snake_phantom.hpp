// tests/nodes/segmentation/snake_phantom.hpp — truth of the analytic phantom on an image slice:
// the LV blood-pool cross-section (an ellipse: slices are perpendicular to the long axis) as a
// pixel polygon, and the start circle of the accuracy goal (half the true radius, at the centre).
#pragma once

#include <cmath>
#include <optional>
#include <vector>

#include "core/phantom/phantom_model.hpp"
#include "nodes/segmentation/bspline_snake.hpp"

namespace cathflow::snake::test {

/// The LV blood-pool section of slice `k` at `phase` as a pixel polygon (n points), or nullopt
/// when the slice plane misses the blood pool.
inline std::optional<std::vector<Point2>> lv_truth_polygon(const phantom::HeartModel& m, int phase,
                                                           int k, int n = 720) {
  const VolumeGeometry g = m.geometry();
  const Mat4 to_index = inverse(g.index_to_patient);
  const phantom::PhaseShape& s = m.shape(phase);
  const Vec3 centre_patient =
      g.to_patient({0.5 * (g.size[0] - 1), 0.5 * (g.size[1] - 1), double(k)});
  const double zh = m.to_heart(centre_patient).z;
  if (zh > s.base_z) return std::nullopt;
  const double w = (zh - s.lv_blood.centre.z) / s.lv_blood.semi_axes.z;
  if (std::abs(w) >= 1) return std::nullopt;
  const double f = std::sqrt(1 - w * w);
  std::vector<Point2> poly;
  for (int i = 0; i < n; ++i) {
    const double t = 2 * M_PI * i / n;
    const Vec3 q{s.lv_blood.centre.x + s.lv_blood.semi_axes.x * f * std::cos(t),
                 s.lv_blood.centre.y + s.lv_blood.semi_axes.y * f * std::sin(t), zh};
    const Vec3 ijk = to_index.transform_point(m.to_patient(q));
    poly.push_back({ijk.x, ijk.y});
  }
  return poly;
}

/// A circle of half the equivalent radius of `truth`, centred on its centroid.
inline std::vector<Point2> half_radius_circle(const std::vector<Point2>& truth, int n = 64) {
  const Point2 c = centroid(truth);
  const double r = 0.5 * std::sqrt(std::abs(signed_area(truth)) / M_PI);
  std::vector<Point2> p;
  for (int i = 0; i < n; ++i)
    p.push_back({c.x + r * std::cos(2 * M_PI * i / n), c.y + r * std::sin(2 * M_PI * i / n)});
  return p;
}

}  // namespace cathflow::snake::test
