// tests/nodes/segmentation/snake_phantom.hpp — truth of the analytic phantom on an image slice:
// the LV blood-pool cross-section (an ellipse: slices are perpendicular to the long axis) as a
// pixel polygon, and the start circle of the accuracy goal (half the true radius, at the centre).
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>
#include <vector>

#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "nodes/segmentation/bspline_snake.hpp"
#include "snake_synthetic.hpp"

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

/// Depth (mm, along the heart's long axis) of the LV blood pool at in-plane ellipse level rho2
/// ((x/a)^2 + (y/b)^2 about the axis) within the slab z in [z0, z1].
inline double lv_blood_depth(const phantom::PhaseShape& s, double rho2, double z0, double z1) {
  if (rho2 >= 1) return 0;
  const double h = s.lv_blood.semi_axes.z * std::sqrt(1 - rho2);
  const double lo = std::max(z0, s.lv_blood.centre.z - h);
  const double hi = std::min({z1, s.lv_blood.centre.z + h, s.base_z});
  return std::max(0.0, hi - lo);
}

/// The LV blood pool of slice k as the image shows it. A slice's voxels average its slab (heart
/// z in [zc - T/2, zc + T/2], T = the slice spacing), so a pixel is blood in the image when the
/// blood pool fills at least half of the slab's depth there. The depth of the truncated
/// ellipsoid depends only on the in-plane ellipse level rho, so that region is the concentric
/// ellipse rho <= rho* with depth(rho*) = T / 2 (bisection; depth falls with rho). Where the
/// slab lies inside the blood pool's z range this is exactly the section at the slab centre; at
/// the apex cap and at the base plane it is what the partial-volume image holds.
/// "The structure is on the slice" = this region is not empty: the blood pool fills at least
/// half the slab on the long axis. nullopt otherwise.
/// Fraction of slice k's slab depth that the LV blood pool fills on the long axis (0..1).
inline double lv_axis_fill(const phantom::HeartModel& m, int phase, int k) {
  const VolumeGeometry g = m.geometry();
  const double zc =
      m.to_heart(g.to_patient({0.5 * (g.size[0] - 1), 0.5 * (g.size[1] - 1), double(k)})).z;
  const double T = g.spacing[2];
  return lv_blood_depth(m.shape(phase), 0, zc - T / 2, zc + T / 2) / T;
}

struct SlabTruth {
  double rho = 0;                              // level of the truth ellipse, 0 < rho <= 1
  double centre_rho = 0;                       // level of the section at the slab centre (0: none)
  double axis_fill = 0;                        // fraction of the slab depth filled on the long axis
  std::vector<Point2> polygon;                 // pixels, n points
  Box box;                                     // bounding box of the polygon, plus a pixel
  std::function<bool(double, double)> inside;  // exact test at pixel (x, y)
};
inline std::optional<SlabTruth> lv_slab_truth(const phantom::HeartModel& m, int phase, int k,
                                              int n = 720) {
  const VolumeGeometry g = m.geometry();
  const phantom::PhaseShape& s = m.shape(phase);
  const double zc =
      m.to_heart(g.to_patient({0.5 * (g.size[0] - 1), 0.5 * (g.size[1] - 1), double(k)})).z;
  const double T = g.spacing[2], z0 = zc - T / 2, z1 = zc + T / 2;
  auto depth = [&](double rho) { return lv_blood_depth(s, rho * rho, z0, z1); };
  if (depth(0) < T / 2) return std::nullopt;
  double lo = 0, hi = 1;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (depth(mid) >= T / 2 ? lo : hi) = mid;
  }
  SlabTruth t;
  t.rho = lo;
  t.axis_fill = depth(0) / T;
  const double w = (zc - s.lv_blood.centre.z) / s.lv_blood.semi_axes.z;
  t.centre_rho = zc <= s.base_z && std::abs(w) < 1 ? std::sqrt(1 - w * w) : 0;
  const Mat4 to_index = inverse(g.index_to_patient);
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    const Vec3 q{s.lv_blood.centre.x + s.lv_blood.semi_axes.x * t.rho * std::cos(a),
                 s.lv_blood.centre.y + s.lv_blood.semi_axes.y * t.rho * std::sin(a), zc};
    const Vec3 ijk = to_index.transform_point(m.to_patient(q));
    t.polygon.push_back({ijk.x, ijk.y});
  }
  t.box = bbox(t.polygon);
  t.box = {t.box.x0 - 1, t.box.y0 - 1, t.box.x1 + 1, t.box.y1 + 1};
  const double r2 = t.rho * t.rho;
  t.inside = [&m, g, k, s, r2](double x, double y) {
    const Vec3 q = m.to_heart(g.to_patient({x, y, double(k)}));
    const double u = (q.x - s.lv_blood.centre.x) / s.lv_blood.semi_axes.x,
                 v = (q.y - s.lv_blood.centre.y) / s.lv_blood.semi_axes.y;
    return u * u + v * v <= r2;
  };
  return t;
}

/// Whether the LV blood pool is on slice k at `phase`, as the accuracy test defines it (see
/// snake_phantom_test.cpp): on = the slab truth exists and the slab is not the apex-tip slab;
/// apex_tip = the truth exists but the blood pool's apex lies inside the slab's depth, so the slab
/// holds a dome of blood whose depth falls from its axis value to 0 at its rim: the image is a
/// smooth ramp there with its edge at the rim, and the half-depth line the truth uses is no edge
/// (measured: 27 - 47 px regions inside snakes of some 140 px; Dice about 0.5). A 2-D contour of
/// that slab is a convention, not a structure; its blood is counted by volume instead (the
/// partial-volume estimate past the structure's end). knife_edge = the base plane cuts the slab
/// with an axis fill within 0.5 +- 0.05: the truth's half-depth rule flips between the whole
/// section and nothing there, while the image shows the same region at 45 - 55 % contrast
/// (present or absent are both accepted; shape is scored where both have a contour).
struct SlabClass {
  std::optional<SlabTruth> truth;
  bool on = false, knife_edge = false, apex_tip = false;
  double axis_fill = 0;
};
inline SlabClass classify_slab(const phantom::HeartModel& m, int phase, int k) {
  SlabClass c;
  const VolumeGeometry g = m.geometry();
  c.truth = lv_slab_truth(m, phase, k);
  const double zc =
      m.to_heart(g.to_patient({0.5 * (g.size[0] - 1), 0.5 * (g.size[1] - 1), double(k)})).z;
  const double T = g.spacing[2];
  const auto& b = m.shape(phase).lv_blood;
  const double tip = b.centre.z - b.semi_axes.z;
  c.apex_tip = c.truth && tip > zc - T / 2 && tip < zc + T / 2;
  c.on = c.truth && !c.apex_tip;
  c.axis_fill = lv_axis_fill(m, phase, k);
  const bool at_base = zc + 0.5 * T > m.shape(phase).base_z;
  c.knife_edge = at_base && std::abs(c.axis_fill - 0.5) < 0.05;
  return c;
}

/// The LV blood volume (mm^3) in each slice's slab at `phase`: the noise-free partial-volume
/// fractions of the phantom's own rasterisation, summed per slice.
inline std::vector<double> lv_slab_volumes_mm3(const phantom::HeartModel& m, int phase) {
  const VolumeGeometry g = m.geometry();
  const std::vector<float> f = phantom::lv_blood_fraction(m, phase);
  const std::size_t n = static_cast<std::size_t>(g.size[0]) * g.size[1];
  const double voxel = g.spacing[0] * g.spacing[1] * g.spacing[2];
  std::vector<double> v(g.size[2], 0.0);
  for (std::size_t i = 0; i < f.size(); ++i) v[i / n] += f[i] * voxel;
  return v;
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
