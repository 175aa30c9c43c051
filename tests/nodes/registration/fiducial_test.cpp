// Fiducial correction (OpenCV solvePnP): a known 5 mm / 3 degree patient motion is recovered to
// <= 0.5 mm and <= 0.5 degree from fiducials with 0.2 px picking noise; exactly without noise;
// RMS errors are reported in px and mm at the isocentre; bad input is refused clearly.
#include "nodes/registration/fiducial.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "nodes/registration/carm.hpp"
#include "nodes/registration/rigid.hpp"
#include "nodes/registration/simulation.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::registration;

namespace {

struct Scenario {
  Projection nominal;           // patient -> pixels before the motion
  std::vector<Vec3> fiducials;  // patient mm
  Mat4 motion;                  // the true patient motion (patient -> patient)
  Vec3 centroid;
};

Scenario make_scenario(double primary, double secondary) {
  const SimulatedSuite s = default_simulated_suite(primary, secondary);
  Scenario sc;
  sc.nominal = suite_projection(s, s.table_pose, s.carm_pose);
  const Vec3 c = s.heart_centre_patient;
  sc.fiducials = {c + Vec3{-60, -40, 50}, c + Vec3{55, -45, 45}, c + Vec3{50, 40, -55},
                  c + Vec3{-45, 35, -60}, c + Vec3{10, -70, -5}, c + Vec3{-15, 65, 20},
                  c + Vec3{70, 5, 10},    c + Vec3{-70, 10, -15}};
  sc.centroid = {};
  for (const auto& f : sc.fiducials) sc.centroid += f;
  sc.centroid = sc.centroid / static_cast<double>(sc.fiducials.size());
  // 3 degrees about an oblique axis through the centroid, then 5 mm along an oblique direction.
  const Vec3 shift = normalized(Vec3{3, -4, 2}) * 5.0;
  sc.motion = rigid_about(rotation_axis_angle({1, 2, -1}, 3 * kDegToRad), sc.centroid, shift);
  return sc;
}

std::vector<std::array<double, 2>> observe(const Scenario& sc, double noise_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, noise_px);
  std::vector<std::array<double, 2>> px;
  for (const auto& f : sc.fiducials) {
    auto uv = sc.nominal.project(sc.motion.transform_point(f));
    if (noise_px > 0) uv = {uv[0] + n(rng), uv[1] + n(rng)};
    px.push_back(uv);
  }
  return px;
}

}  // namespace

TEST_CASE("fiducial correction recovers a 5 mm / 3 degree motion exactly without noise",
          "[registration][fiducial]") {
  const Scenario sc = make_scenario(30, 15);
  const auto px = observe(sc, 0, 1);
  const FiducialFit fit = refine_with_fiducials(sc.nominal, sc.fiducials, px);
  const RigidResidual r = rigid_residual(sc.motion, fit.correction.matrix, sc.centroid);
  INFO("residual " << r.angle_deg << " deg, " << r.distance_mm << " mm");
  CHECK(r.angle_deg < 1e-5);
  CHECK(r.distance_mm < 1e-5);
  CHECK(fit.rms_before_px > 10);  // the motion is visible: tens of pixels
  CHECK(fit.rms_after_px < 1e-5);
  CHECK(std::abs(fit.rotation_deg - 3.0) < 1e-5);
  CHECK(std::abs(fit.translation_mm - 5.0) < 1e-5);
  CHECK(fit.correction.from == "patient");
  CHECK(fit.correction.to == "patient");
  CHECK(fit.corrected.from == "patient");
}

TEST_CASE(
    "fiducial correction recovers a 5 mm / 3 degree motion to 0.5 mm / 0.5 degree with "
    "picking noise",
    "[registration][fiducial]") {
  for (auto angles : {std::array<double, 2>{30, 15}, {-32, 2}, {0, 0}, {60, -25}}) {
    const Scenario sc = make_scenario(angles[0], angles[1]);
    for (unsigned seed = 1; seed <= 5; ++seed) {
      const auto px = observe(sc, 0.2, seed);
      const FiducialFit fit = refine_with_fiducials(sc.nominal, sc.fiducials, px);
      const RigidResidual r = rigid_residual(sc.motion, fit.correction.matrix, sc.centroid);
      double worst_mm = 0;  // over the fiducials themselves
      for (const auto& f : sc.fiducials)
        worst_mm = std::max(worst_mm, norm(sc.motion.transform_point(f) - fit.correction.apply(f)));
      INFO(clinical_angles(angles[0], angles[1])
           << " seed " << seed << ": residual " << r.angle_deg << " deg, " << r.distance_mm
           << " mm at the centroid, " << worst_mm << " mm worst fiducial; RMS " << fit.rms_before_px
           << " -> " << fit.rms_after_px << " px (" << fit.rms_after_mm << " mm at the isocentre)");
      CHECK(r.angle_deg <= 0.5);
      CHECK(r.distance_mm <= 0.5);
      CHECK(worst_mm <= 0.5);
      CHECK(fit.rms_after_px < 0.4);  // about the picking noise
      CHECK(std::abs(fit.rms_after_mm - fit.rms_after_px * pixel_size_at_isocentre_mm(sc.nominal)) <
            1e-12);
    }
  }
}

TEST_CASE("fiducial correction refuses unusable input", "[registration][fiducial]") {
  const Scenario sc = make_scenario(30, 15);
  const auto px = observe(sc, 0, 1);
  std::vector<Vec3> three(sc.fiducials.begin(), sc.fiducials.begin() + 3);
  std::vector<std::array<double, 2>> three_px(px.begin(), px.begin() + 3);
  CHECK_THROWS_WITH(refine_with_fiducials(sc.nominal, three, three_px),
                    Catch::Contains("at least 4 fiducials, found 3"));
  CHECK_THROWS_WITH(refine_with_fiducials(sc.nominal, sc.fiducials, three_px),
                    Catch::Contains("8 3-D positions but 3 pixel positions"));
  const std::vector<Vec3> line{{0, 0, 0}, {10, 0, 0}, {20, 0, 0}, {30, 0, 0}};
  CHECK_THROWS_WITH(refine_with_fiducials(sc.nominal, line, {{1, 1}, {2, 2}, {3, 3}, {4, 4}}),
                    Catch::Contains("collinear"));
  // A projection from voxel indices is not a rigid pose: refused, telling what to connect.
  const SimulatedSuite s = default_simulated_suite();
  const Projection from_voxels = suite_projection(s, s.table_pose, s.carm_pose, "mri_image");
  CHECK_THROWS_WITH(refine_with_fiducials(from_voxels, sc.fiducials, px),
                    Catch::Contains("not a C-arm pinhole projection"));
}
