// The registration chain: a phantom point through image -> patient -> MR table -> X-ray table ->
// C-arm -> pixels equals a direct, step-by-step computation (no matrix composition, the detector
// hit found by intersecting the ray with the detector plane); frame mismatches are refused with
// messages naming both frames.
#include "nodes/registration/chain.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "nodes/registration/carm.hpp"
#include "nodes/registration/rigid.hpp"
#include "nodes/registration/simulation.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::registration;

namespace {

// R p + t with the 3x3 and translation of m, and R^T (p - t) for its inverse (m rigid).
Vec3 rigid_apply(const Mat4& m, const Vec3& p) {
  Vec3 r;
  for (int i = 0; i < 3; ++i) r[i] = m(i, 0) * p.x + m(i, 1) * p.y + m(i, 2) * p.z + m(i, 3);
  return r;
}
Vec3 rigid_apply_inverse(const Mat4& m, const Vec3& p) {
  const Vec3 q{p.x - m(0, 3), p.y - m(1, 3), p.z - m(2, 3)};
  Vec3 r;
  for (int i = 0; i < 3; ++i) r[i] = m(0, i) * q.x + m(1, i) * q.y + m(2, i) * q.z;
  return r;
}

// Direct computation of the pixel of voxel (i, j, k) for the simulated suite (HFS or FFS).
std::array<double, 2> direct_pixel(const SimulatedSuite& s, const Vec3& ijk) {
  // 1. DICOM geometry: origin + i * (row dir * spacing) + j * (col dir * spacing) + k * step.
  const Mat4& g = s.mri.index_to_patient;
  const Vec3 origin{g(0, 3), g(1, 3), g(2, 3)};
  const Vec3 ci{g(0, 0), g(1, 0), g(2, 0)}, cj{g(0, 1), g(1, 1), g(2, 1)},
      ck{g(0, 2), g(1, 2), g(2, 2)};
  const Vec3 patient = origin + ci * ijk.x + cj * ijk.y + ck * ijk.z;
  // 2. Patient position: HFS keeps the axes; FFS turns left/right and head/feet around.
  Vec3 scanner = patient;
  if (s.position == PatientPosition::FFS) scanner = {-patient.x, patient.y, -patient.z};
  REQUIRE((s.position == PatientPosition::HFS || s.position == PatientPosition::FFS));
  const Vec3 mr_table = rigid_apply(s.scanner_to_mr_table.matrix, scanner);
  // 3. Sliding table transfer.
  const Vec3 xray_table = rigid_apply(s.mr_to_xray_table.matrix, mr_table);
  // 4. Tracking: table frame -> table marker -> tracker -> C-arm marker -> C-arm.
  const Vec3 table_marker = rigid_apply_inverse(s.table_marker_to_table.matrix, xray_table);
  const Vec3 tracker = rigid_apply(s.table_pose.matrix, table_marker);
  const Vec3 carm_marker = rigid_apply_inverse(s.carm_pose.matrix, tracker);
  const Vec3 carm = rigid_apply(s.carm_marker_to_carm.matrix, carm_marker);
  // 5. The C-arm: source, detector plane, image axes from the DICOM angle definitions.
  const double a = s.carm.primary_angle_deg * kDegToRad, b = s.carm.secondary_angle_deg * kDegToRad;
  const Vec3 d{std::sin(a) * std::cos(b), -std::cos(a) * std::cos(b), std::sin(b)};
  const Vec3 u{std::cos(a), std::sin(a), 0};
  const Vec3 v = cross(u, d);  // (u, v, d) is left-handed: u x v = -d, so v = u x d
  const Vec3 src = d * -s.carm.source_to_isocentre_mm;
  const Vec3 det = d * (s.carm.source_to_image_mm - s.carm.source_to_isocentre_mm);
  const double t = dot(det - src, d) / dot(carm - src, d);
  const Vec3 hit = src + (carm - src) * t;
  const auto pp = s.carm.principal_point_or_centre();
  return {pp[0] + dot(hit - det, u) / s.carm.pixel_spacing_mm[0],
          pp[1] + dot(hit - det, v) / s.carm.pixel_spacing_mm[1]};
}

}  // namespace

TEST_CASE("the full chain equals a direct computation", "[registration][chain]") {
  for (auto pos : {PatientPosition::HFS, PatientPosition::FFS})
    for (auto angles : {std::array<double, 2>{30, 15}, {-32, 2}, {0, 0}, {90, -20}}) {
      SimulatedSuite s = default_simulated_suite(angles[0], angles[1]);
      s.position = pos;
      const Projection p =
          compose_chain(suite_chain(s, s.table_pose, s.carm_pose), carm_projection(s.carm));
      CHECK(p.from == "mri_image");
      const Projection p2 = suite_projection(s, s.table_pose, s.carm_pose, "mri_image");
      double worst = 0;
      for (const Vec3 ijk : {Vec3{0, 0, 0}, Vec3{127.5, 127.5, 5.5}, Vec3{10, 240, 11},
                             Vec3{255, 3, 2}, Vec3{64.25, 190.75, 8}}) {
        const auto e = direct_pixel(s, ijk);
        const auto uv = p.project(ijk);
        const auto uv2 = p2.project(ijk);
        worst = std::max({worst, std::abs(uv[0] - e[0]), std::abs(uv[1] - e[1]),
                          std::abs(uv2[0] - e[0]), std::abs(uv2[1] - e[1])});
      }
      INFO(to_string(pos) << " " << clinical_angles(angles[0], angles[1]) << ": worst " << worst
                          << " px");
      CHECK(worst <= 1e-6);
    }
}

TEST_CASE("the simulated suite puts the heart near the isocentre", "[registration][chain]") {
  const SimulatedSuite s = default_simulated_suite();
  const Transform p2c = compose_chain(suite_chain(s, s.table_pose, s.carm_pose));
  CHECK(p2c.from == "mri_image");
  CHECK(p2c.to == "carm");
  const Transform patient_to_carm =
      compose_chain({{"PatientToTable", suite_patient_to_mr_table(s)},
                     {"TableTransfer", s.mr_to_xray_table},
                     {"TrackedPose", suite_xray_table_to_carm(s, s.table_pose, s.carm_pose)}});
  const Vec3 h = patient_to_carm.apply(s.heart_centre_patient);
  CHECK(norm(h - Vec3{6, -4, 9.5}) < 1e-9);
  CHECK(rigidity_error(patient_to_carm.matrix) < 1e-12);
  const auto uv = suite_projection(s, s.table_pose, s.carm_pose).project(s.heart_centre_patient);
  CHECK(std::abs(uv[0] - 511.5) < 150);
  CHECK(std::abs(uv[1] - 511.5) < 150);
}

TEST_CASE("a deliberate frame mismatch is refused, naming both frames", "[registration][chain]") {
  const SimulatedSuite s = default_simulated_suite();
  // TableTransfer before PatientToTable.
  std::vector<ChainLink> wrong = {{"DicomToPatient", index_to_patient_transform(s.mri)},
                                  {"TableTransfer", s.mr_to_xray_table},
                                  {"PatientToTable", suite_patient_to_mr_table(s)}};
  CHECK_THROWS_AS(compose_chain(wrong), std::invalid_argument);
  CHECK_THROWS_WITH(compose_chain(wrong),
                    Catch::Contains("TableTransfer (maps 'mr_table' -> 'xray_table')") &&
                        Catch::Contains("cannot follow DicomToPatient (maps 'mri_image' -> "
                                        "'patient')") &&
                        Catch::Contains("expected a transform from 'patient', found one from "
                                        "'mr_table'"));
  // A chain that stops at the X-ray table, then the C-arm projection.
  std::vector<ChainLink> short_chain = {{"PatientToTable", suite_patient_to_mr_table(s)},
                                        {"TableTransfer", s.mr_to_xray_table}};
  CHECK_THROWS_WITH(compose_chain(short_chain, carm_projection(s.carm), "CArmProjection"),
                    Catch::Contains("CArmProjection (from 'carm' to pixels) cannot follow "
                                    "TableTransfer") &&
                        Catch::Contains("expected a projection from 'xray_table', found one "
                                        "from 'carm'"));
  // core's compose() itself refuses too.
  CHECK_THROWS_WITH(compose(s.mr_to_xray_table, suite_patient_to_mr_table(s)),
                    Catch::Contains("'xray_table'") && Catch::Contains("'patient'"));
  CHECK_THROWS_AS(compose_chain({}), std::invalid_argument);
}

TEST_CASE("rigid fit recovers a tool pose exactly without noise", "[registration][chain]") {
  const SimulatedSuite s = default_simulated_suite();
  std::vector<Vec3> measured;
  for (const auto& m : s.carm_tool_markers) measured.push_back(s.carm_pose.apply(m));
  const Mat4 fit = fit_rigid(s.carm_tool_markers, measured);
  CHECK(max_abs_diff(fit, s.carm_pose.matrix) < 1e-9);
  CHECK_THROWS_AS(fit_rigid({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}),
                  std::invalid_argument);
}
