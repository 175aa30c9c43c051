// Frames from DICOM: voxel index -> patient (round trip <= 1e-6 mm) and patient -> table by
// Patient Position (every defined term, each axis checked against the anatomy).
#include "nodes/registration/frames.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>

#include "nodes/registration/rigid.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::registration;

namespace {

// A geometry built the DICOM way: row direction, column direction (Image Orientation), pixel
// spacing (row spacing, column spacing), slice normal times slice spacing, Image Position.
VolumeGeometry oblique_geometry() {
  VolumeGeometry g;
  g.size = {256, 216, 12};
  g.spacing = {0.7014, 0.7014, 7.0};
  const Mat4 R = rotation_axis_angle({0.3, -0.5, 0.8}, 0.6);
  const Vec3 row = R.transform_vector({1, 0, 0}), col = R.transform_vector({0, 1, 0});
  const Vec3 normal = cross(row, col);
  g.index_to_patient = Mat4::from_axes(row * g.spacing[0], col * g.spacing[1],
                                       normal * g.spacing[2], {-120.5, -95.25, 210.0});
  return g;
}

}  // namespace

TEST_CASE("DicomToPatient maps voxel indices to LPS and back within 1e-6 mm",
          "[registration][frames]") {
  const VolumeGeometry g = oblique_geometry();
  const Transform t = index_to_patient_transform(g);
  CHECK(t.from == "mri_image");
  CHECK(t.to == "patient");
  const Transform back = t.inverse();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ui(0, 255), uj(0, 215), uk(0, 11);
  double worst = 0;
  for (int n = 0; n < 1000; ++n) {
    const Vec3 ijk{ui(rng), uj(rng), uk(rng)};
    const Vec3 p = t.apply(ijk);
    // The patient position is origin + i * spacing_i * row + ... (direct, no matrix).
    CHECK(norm(p - g.to_patient(ijk)) < 1e-9);
    const Vec3 ijk2 = back.apply(p);
    // Round trip error expressed in mm.
    worst = std::max(worst, norm(t.apply(ijk2) - p));
    worst =
        std::max(worst, norm(Vec3{(ijk2.x - ijk.x) * g.spacing[0], (ijk2.y - ijk.y) * g.spacing[1],
                                  (ijk2.z - ijk.z) * g.spacing[2]}));
  }
  INFO("worst round trip " << worst << " mm");
  CHECK(worst <= 1e-6);
  // Voxel (0,0,0) is the Image Position.
  CHECK(norm(t.apply({0, 0, 0}) - Vec3{-120.5, -95.25, 210.0}) < 1e-12);
}

TEST_CASE("DicomToPatient refuses singular or non-finite geometry", "[registration][frames]") {
  VolumeGeometry g = oblique_geometry();
  g.index_to_patient(0, 2) = g.index_to_patient(0, 0);
  g.index_to_patient(1, 2) = g.index_to_patient(1, 0);
  g.index_to_patient(2, 2) = g.index_to_patient(2, 0);  // slice axis parallel to rows
  CHECK_THROWS_WITH(index_to_patient_transform(g), Catch::Contains("singular"));
  g = oblique_geometry();
  g.index_to_patient(1, 3) = std::nan("");
  CHECK_THROWS_WITH(index_to_patient_transform(g), Catch::Contains("not finite"));
}

TEST_CASE("PatientToTable rotations follow the Patient Position anatomy",
          "[registration][frames]") {
  // Table axes: +x table left (for HFS), +y down into the table, +z head end.
  const Vec3 X{1, 0, 0}, Y{0, 1, 0}, Z{0, 0, 1};
  struct Case {
    const char* term;
    Vec3 left, posterior, head;  // images of the patient's L, P, H directions
  };
  const Case cases[] = {
      {"HFS", X, Y, Z},   {"FFS", -X, Y, -Z}, {"HFP", -X, -Y, Z}, {"FFP", X, -Y, -Z},
      {"HFDL", Y, -X, Z}, {"HFDR", -Y, X, Z}, {"FFDL", Y, X, -Z}, {"FFDR", -Y, -X, -Z},
  };
  for (const auto& c : cases) {
    INFO(c.term);
    const auto pos = patient_position_from_string(c.term);
    REQUIRE(pos);
    CHECK(to_string(*pos) == c.term);
    const Mat4 R = patient_to_table_rotation(*pos);
    CHECK(rigidity_error(R) < 1e-15);  // proper rotation
    CHECK(norm(R.transform_vector({1, 0, 0}) - c.left) < 1e-15);
    CHECK(norm(R.transform_vector({0, 1, 0}) - c.posterior) < 1e-15);
    CHECK(norm(R.transform_vector({0, 0, 1}) - c.head) < 1e-15);
  }
  // Supine: the back is down on the table; prone: the face is down; decubitus left: left down.
  CHECK(patient_to_table_rotation(PatientPosition::HFS).transform_vector({0, 1, 0}).y == 1);
  CHECK(patient_to_table_rotation(PatientPosition::FFP).transform_vector({0, -1, 0}).y == 1);
  CHECK(patient_to_table_rotation(PatientPosition::HFDL).transform_vector({1, 0, 0}).y == 1);
  CHECK(patient_to_table_rotation(PatientPosition::FFDR).transform_vector({-1, 0, 0}).y == 1);
  // Head first: the head toward the table's head end (the gantry); feet first: away.
  CHECK(patient_to_table_rotation(PatientPosition::HFDR).transform_vector({0, 0, 1}).z == 1);
  CHECK(patient_to_table_rotation(PatientPosition::FFS).transform_vector({0, 0, 1}).z == -1);

  CHECK(patient_position_from_string(" hfs ") == PatientPosition::HFS);
  CHECK_FALSE(patient_position_from_string("LFP"));
  CHECK_FALSE(patient_position_from_string(""));

  const Transform t = patient_to_table_transform(PatientPosition::FFS, {5, -10, 250});
  CHECK(t.from == "patient");
  CHECK(t.to == "mr_table");
  CHECK(norm(t.apply({1, 2, 3}) - Vec3{5 - 1, -10 + 2, 250 - 3}) < 1e-12);
}
