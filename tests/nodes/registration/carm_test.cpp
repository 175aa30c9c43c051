// Analytic oracles of the C-arm projection (issue 7): isocentre -> principal point,
// magnification SID/SOD, LAO 90 puts the detector on the patient's left, cranial tilt moves it
// toward the head, RAO/caudal mirror them; all to 1e-9 px (or mm). Also a cross-check against an
// independent ray/plane construction for arbitrary angles.
#include "nodes/registration/carm.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "nodes/registration/rigid.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::registration;

namespace {

constexpr double kTolPx = 1e-9;
constexpr double kTolMm = 1e-9;

CArmGeometry issue_geometry(double primary = 0, double secondary = 0) {
  CArmGeometry g;
  g.primary_angle_deg = primary;
  g.secondary_angle_deg = secondary;
  g.source_to_image_mm = 1200;
  g.source_to_isocentre_mm = 800;
  g.pixel_spacing_mm = {0.2, 0.2};
  g.width = 1024;
  g.height = 1024;
  return g;
}

double dist(const Vec3& a, const Vec3& b) {
  return norm(a - b);
}

}  // namespace

TEST_CASE("isocentre projects to the principal point at every angle", "[registration][carm]") {
  for (double a : {-180.0, -120.0, -90.0, -32.0, 0.0, 17.5, 45.0, 90.0, 135.0, 180.0})
    for (double b : {-90.0, -40.0, -2.0, 0.0, 2.0, 30.0, 90.0}) {
      CArmGeometry g = issue_geometry(a, b);
      g.principal_point = std::array<double, 2>{500.25, 530.75};
      const Projection p = carm_projection(g);
      double w = 0;
      const auto uv = p.project({0, 0, 0}, &w);
      INFO("primary " << a << " secondary " << b);
      CHECK(std::abs(uv[0] - 500.25) <= kTolPx);
      CHECK(std::abs(uv[1] - 530.75) <= kTolPx);
      CHECK(std::abs(w - 800.0) <= kTolMm);  // depth of the isocentre = SOD
    }
  // Default principal point: the image centre with pixel centres at integers.
  const auto uv = carm_projection(issue_geometry()).project({0, 0, 0});
  CHECK(std::abs(uv[0] - 511.5) <= kTolPx);
  CHECK(std::abs(uv[1] - 511.5) <= kTolPx);
}

TEST_CASE("10 mm toward the patient's left at the isocentre moves 10 SID/SOD/spacing px",
          "[registration][carm]") {
  const Projection p = carm_projection(issue_geometry());  // AP
  const auto c = p.project({0, 0, 0});
  const auto left = p.project({10, 0, 0});
  CHECK(std::abs((left[0] - c[0]) - 75.0) <= kTolPx);  // 10 * 1200 / 800 / 0.2
  CHECK(std::abs(left[1] - c[1]) <= kTolPx);
  // The head is at the top of the image (v decreases), the feet at the bottom.
  const auto head = p.project({0, 0, 10});
  CHECK(std::abs((head[1] - c[1]) + 75.0) <= kTolPx);
  CHECK(std::abs(head[0] - c[0]) <= kTolPx);
  // Another geometry, anisotropic pixels: 10 * 1000 / 750 / 0.3 and / 0.25.
  CArmGeometry g = issue_geometry();
  g.source_to_image_mm = 1000;
  g.source_to_isocentre_mm = 750;
  g.pixel_spacing_mm = {0.3, 0.25};
  const Projection q = carm_projection(g);
  const auto c2 = q.project({0, 0, 0});
  CHECK(std::abs((q.project({10, 0, 0})[0] - c2[0]) - 10.0 * 1000 / 750 / 0.3) <= kTolPx);
  CHECK(std::abs((q.project({0, 0, -10})[1] - c2[1]) - 10.0 * 1000 / 750 / 0.25) <= kTolPx);
  CHECK(std::abs(pixel_size_at_isocentre_mm(p) - 0.2 * 800 / 1200) <= 1e-15);
}

TEST_CASE("LAO 90 puts the detector on the patient's left, RAO 90 on the right",
          "[registration][carm]") {
  const CArmGeometry lao = issue_geometry(90, 0);
  CHECK(dist(detector_centre(lao), {400, 0, 0}) <= kTolMm);   // SID - SOD toward +x (left)
  CHECK(dist(source_position(lao), {-800, 0, 0}) <= kTolMm);  // the source on the right
  const Projection p = carm_projection(lao);
  const auto c = p.project({0, 0, 0});
  // Points on the central ray (along the patient's left-right axis) all land on the principal
  // point; the one on the left is nearer the detector (deeper from the source).
  double w = 0;
  const auto l = p.project({100, 0, 0}, &w);
  CHECK(std::abs(l[0] - c[0]) <= kTolPx);
  CHECK(std::abs(l[1] - c[1]) <= kTolPx);
  CHECK(std::abs(w - 900.0) <= kTolMm);
  // Seen from the patient's left, the chest (anterior, -y) is on the image's left.
  CHECK(std::abs((p.project({0, -10, 0})[0] - c[0]) + 75.0) <= kTolPx);
  CHECK(std::abs((p.project({0, 0, 10})[1] - c[1]) + 75.0) <= kTolPx);

  const CArmGeometry rao = issue_geometry(-90, 0);
  CHECK(dist(detector_centre(rao), {-400, 0, 0}) <= kTolMm);
  CHECK(dist(source_position(rao), {800, 0, 0}) <= kTolMm);
  // AP: the detector above the chest (anterior = -y).
  CHECK(dist(detector_centre(issue_geometry()), {0, -400, 0}) <= kTolMm);
}

TEST_CASE("cranial tilt moves the detector toward the head, caudal toward the feet",
          "[registration][carm]") {
  const CArmGeometry cra = issue_geometry(0, 30);
  const Vec3 d = detector_centre(cra);
  CHECK(std::abs(d.z - 400 * std::sin(30 * kDegToRad)) <= kTolMm);
  CHECK(d.z > 0);
  CHECK(std::abs(d.y + 400 * std::cos(30 * kDegToRad)) <= kTolMm);
  CHECK(std::abs(d.x) <= kTolMm);
  CHECK(dist(detector_centre(issue_geometry(0, 90)), {0, 0, 400}) <= kTolMm);
  CHECK(detector_centre(issue_geometry(0, -30)).z < 0);
  // Under a cranial tilt, left-right is unchanged: still +75 px for 10 mm to the left.
  const Projection p = carm_projection(cra);
  const auto c = p.project({0, 0, 0});
  CHECK(std::abs((p.project({10, 0, 0})[0] - c[0]) - 75.0) <= kTolPx);
  // A point moved along the tilted image's "up" direction (perpendicular to the central ray,
  // toward the head) moves up by exactly 75 px for 10 mm.
  const CArmAxes ax = carm_axes(0, 30);
  CHECK(std::abs((p.project(ax.v * -10.0)[1] - c[1]) + 75.0) <= kTolPx);
  CHECK(ax.v.z < 0);  // "down" in the image still points toward the feet
  // Combined: LAO 90 + cranial 90 still puts the detector at the head.
  CHECK(dist(detector_centre(issue_geometry(90, 90)), {0, 0, 400}) <= kTolMm);
}

TEST_CASE("projection equals an independent ray/detector-plane construction",
          "[registration][carm]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ua(-180, 180), ub(-90, 90), up(-150, 150);
  for (int trial = 0; trial < 200; ++trial) {
    CArmGeometry g = issue_geometry(ua(rng), ub(rng));
    g.principal_point = std::array<double, 2>{480.0 + trial % 7, 530.0 - trial % 5};
    // Axes by explicit rotations of the AP axes (not carm_axes): Rz(alpha) * Rx(-beta).
    const Mat4 R = rotation_axis_angle({0, 0, 1}, g.primary_angle_deg * kDegToRad) *
                   rotation_axis_angle({1, 0, 0}, -g.secondary_angle_deg * kDegToRad);
    const Vec3 u = R.transform_vector({1, 0, 0}), v = R.transform_vector({0, 0, -1}),
               d = R.transform_vector({0, -1, 0});
    const Vec3 src = d * -g.source_to_isocentre_mm;
    const Vec3 det = d * (g.source_to_image_mm - g.source_to_isocentre_mm);
    const Projection p = carm_projection(g);
    for (int k = 0; k < 5; ++k) {
      const Vec3 X{up(rng), up(rng), up(rng)};
      // Ray src + s (X - src) meets the plane (Y - det) . d = 0.
      const double s = dot(det - src, d) / dot(X - src, d);
      const Vec3 hit = src + (X - src) * s;
      const double eu = g.principal_point->at(0) + dot(hit - det, u) / g.pixel_spacing_mm[0];
      const double ev = g.principal_point->at(1) + dot(hit - det, v) / g.pixel_spacing_mm[1];
      const auto uv = p.project(X);
      INFO("trial " << trial << " primary " << g.primary_angle_deg << " secondary "
                    << g.secondary_angle_deg);
      CHECK(std::abs(uv[0] - eu) <= 1e-9);
      CHECK(std::abs(uv[1] - ev) <= 1e-9);
      // detector_point() is the inverse on the detector plane.
      CHECK(dist(detector_point(g, uv[0], uv[1]), hit) <= 1e-9);
    }
  }
}

TEST_CASE("C-arm axes are orthonormal and the view is the detector-side mirror",
          "[registration][carm]") {
  for (double a : {-150.0, -32.0, 0.0, 60.0})
    for (double b : {-45.0, 2.0, 80.0}) {
      const CArmAxes ax = carm_axes(a, b);
      CHECK(std::abs(norm(ax.u) - 1) < 1e-15);
      CHECK(std::abs(norm(ax.v) - 1) < 1e-15);
      CHECK(std::abs(norm(ax.d) - 1) < 1e-15);
      CHECK(std::abs(dot(ax.u, ax.v)) < 1e-15);
      CHECK(std::abs(dot(ax.u, ax.d)) < 1e-15);
      // (u, v, d) is left-handed: u x v = -d.
      CHECK(norm(cross(ax.u, ax.v) + ax.d) < 1e-15);
    }
}

TEST_CASE("invalid C-arm geometry is refused naming the field", "[registration][carm]") {
  CArmGeometry g = issue_geometry();
  g.source_to_image_mm = 700;  // less than SOD
  CHECK_THROWS_WITH(carm_projection(g),
                    Catch::Contains("source_to_image_mm") && Catch::Contains("found 700"));
  g = issue_geometry(200, 0);
  CHECK_THROWS_WITH(carm_projection(g), Catch::Contains("primary_angle_deg"));
  g = issue_geometry(0, 95);
  CHECK_THROWS_WITH(carm_projection(g), Catch::Contains("secondary_angle_deg"));
  g = issue_geometry();
  g.pixel_spacing_mm[1] = 0;
  CHECK_THROWS_WITH(carm_projection(g), Catch::Contains("row spacing"));
  g = issue_geometry();
  g.source_to_isocentre_mm = std::nan("");
  CHECK_THROWS_WITH(carm_projection(g), Catch::Contains("finite"));
  CHECK(clinical_angles(-32, 2) == "RAO 32.0 / CRA 2.0");
  CHECK(clinical_angles(90, 0) == "LAO 90.0");
}
