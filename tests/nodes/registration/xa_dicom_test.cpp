// The C-arm geometry from XA DICOM tags: the real angiogram ../shared/data/xa/angio_0002.dcm
// (angles -32 / 2, no distance or spacing tags) gives a projection from its own tags, printed in
// the log; a written XA file with every tag is read exactly (row spacing first); non-XA and
// unreadable files are refused naming the file.
#include "nodes/registration/xa_dicom.hpp"

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcuid.h>

#include <catch2/catch.hpp>
#include <fstream>

#include "nodes/registration/carm.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::registration;

namespace {

std::filesystem::path write_xa(const std::filesystem::path& dir, const std::string& name,
                               const char* modality, bool with_iso, const char* primary = "41.5") {
  DcmFileFormat ff;
  DcmDataset* ds = ff.getDataset();
  char uid[100];
  ds->putAndInsertString(DCM_SOPClassUID, UID_XRayAngiographicImageStorage);
  ds->putAndInsertString(DCM_SOPInstanceUID,
                         dcmGenerateUniqueIdentifier(uid, SITE_INSTANCE_UID_ROOT));
  ds->putAndInsertString(DCM_Modality, modality);
  ds->putAndInsertString(DCM_PositionerPrimaryAngle, primary);
  ds->putAndInsertString(DCM_PositionerSecondaryAngle, "-12.25");
  ds->putAndInsertString(DCM_DistanceSourceToDetector, "1100");
  ds->putAndInsertString(DCM_DistanceSourceToPatient, "700");
  if (with_iso) ds->putAndInsertString(DCM_DistanceSourceToIsocenter, "765.5");
  ds->putAndInsertString(DCM_ImagerPixelSpacing, "0.184\\0.154");  // row \ column
  ds->putAndInsertUint16(DCM_Rows, 800);
  ds->putAndInsertUint16(DCM_Columns, 960);
  const auto path = dir / name;
  REQUIRE(ff.saveFile(path.string().c_str(), EXS_LittleEndianExplicit).good());
  return path;
}

}  // namespace

TEST_CASE("the real angiogram angio_0002.dcm gives a projection from its own tags",
          "[registration][xa][shared-data]") {
  CATHFLOW_REQUIRE_SHARED_DATA(file, "xa/angio_0002.dcm");
  const CArmGeometry defaults;  // SID 1200, SOD 800, 0.2 mm: used for the tags the file lacks
  const XaGeometryRead r = read_xa_geometry(file, defaults);
  CHECK(r.modality == "XA");
  CHECK(r.geometry.primary_angle_deg == -32.0);
  CHECK(r.geometry.secondary_angle_deg == 2.0);
  CHECK(r.geometry.width == 512);
  CHECK(r.geometry.height == 512);
  // The file has no distances and no imager pixel spacing: defaults, each one reported.
  CHECK(r.geometry.source_to_image_mm == 1200);
  CHECK(r.defaulted.size() == 3);
  const Projection p = carm_projection(r.geometry);
  std::string log = "angio_0002.dcm: " + describe(r.geometry) + "\nfrom the file:";
  for (const auto& s : r.from_file) log += "\n  " + s;
  log += "\ndefaults used:";
  for (const auto& s : r.defaulted) log += "\n  " + s;
  log += "\n" + describe(p);
  WARN(log);
  // RAO 32 / cranial 2: the detector is to the patient's right, above the chest, a little
  // toward the head; the isocentre lands on the image centre.
  const Vec3 d = detector_centre(r.geometry);
  CHECK(d.x < 0);
  CHECK(d.y < 0);
  CHECK(d.z > 0);
  const auto c = p.project({0, 0, 0});
  CHECK(std::abs(c[0] - 255.5) <= 1e-9);
  CHECK(std::abs(c[1] - 255.5) <= 1e-9);
  CHECK(clinical_angles(r.geometry.primary_angle_deg, r.geometry.secondary_angle_deg) ==
        "RAO 32.0 / CRA 2.0");
}

TEST_CASE("an XA file with every geometry tag is read exactly", "[registration][xa]") {
  const auto dir = test::temp_dir("reg_xa");
  const XaGeometryRead r = read_xa_geometry(write_xa(dir, "full.dcm", "XA", true), CArmGeometry{});
  CHECK(r.geometry.primary_angle_deg == 41.5);
  CHECK(r.geometry.secondary_angle_deg == -12.25);
  CHECK(r.geometry.source_to_image_mm == 1100);
  CHECK(r.geometry.source_to_isocentre_mm == 765.5);  // (0018,9402) wins over (0018,1111)
  CHECK(r.geometry.pixel_spacing_mm[0] == 0.154);     // u = column spacing = second value
  CHECK(r.geometry.pixel_spacing_mm[1] == 0.184);
  CHECK(r.geometry.width == 960);
  CHECK(r.geometry.height == 800);
  CHECK(r.defaulted.empty());
  const Projection p = carm_projection(r.geometry);
  const auto c = p.project({0, 0, 0});
  CHECK(std::abs(c[0] - 479.5) <= 1e-9);
  CHECK(std::abs(c[1] - 399.5) <= 1e-9);

  // Without (0018,9402): Distance Source to Patient stands in, and that is reported.
  const XaGeometryRead r2 =
      read_xa_geometry(write_xa(dir, "no_iso.dcm", "XA", false), CArmGeometry{});
  CHECK(r2.geometry.source_to_isocentre_mm == 700);
  REQUIRE(r2.defaulted.size() == 1);
  CHECK_THAT(r2.defaulted[0], Catch::Contains("Distance Source to Patient (0018,1111)"));
}

TEST_CASE("non-XA, unreadable or inconsistent files are refused naming the file",
          "[registration][xa]") {
  const auto dir = test::temp_dir("reg_xa_bad");
  CHECK_THROWS_WITH(read_xa_geometry(write_xa(dir, "mr.dcm", "MR", true), CArmGeometry{}),
                    Catch::Contains("mr.dcm: Modality (0008,0060): expected XA or RF") &&
                        Catch::Contains("found \"MR\""));
  { std::ofstream(dir / "junk.dcm") << "not a DICOM file at all"; }
  CHECK_THROWS_WITH(read_xa_geometry(dir / "junk.dcm", CArmGeometry{}),
                    Catch::Contains("junk.dcm: expected a DICOM file"));
  CHECK_THROWS_WITH(read_xa_geometry(dir / "absent.dcm", CArmGeometry{}),
                    Catch::Contains("absent.dcm") && Catch::Contains("no such file"));
  CHECK_THROWS_WITH(
      read_xa_geometry(write_xa(dir, "bad_angle.dcm", "XA", true, "250"), CArmGeometry{}),
      Catch::Contains("bad_angle.dcm") && Catch::Contains("primary_angle_deg"));
  CHECK_THROWS_WITH(
      read_xa_geometry(write_xa(dir, "text_angle.dcm", "XA", true, "LAO"), CArmGeometry{}),
      Catch::Contains("Positioner Primary Angle (0018,1510)") &&
          Catch::Contains("expected a number"));
}
