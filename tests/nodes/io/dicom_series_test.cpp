// Tests of the DICOM series reader (nodes/io/dicom_series.hpp): the phantom round trip, real data
// (pydicom MR_small variants, rvsc-p09), and a corpus of broken inputs the tests write themselves
// with DCMTK (mixed series, missing IPP, shuffled names, duplicates, mixed orientations, uneven
// spacing, incomplete phases, cumulative trigger times, corrupt files, enhanced multi-frame,
// compressed transfer syntaxes, rescale, DICOMDIR).
#include "nodes/io/dicom_series.hpp"

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>

#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "nodes/io/dicom_codecs.hpp"
#include "nodes/io/phantom_dicom.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::io;
namespace fs = std::filesystem;

namespace {

// ---- a tiny synthetic MR writer for the corpus ----------------------------------------------

struct Synth {
  std::string series_uid = "1.2.826.0.1.3680043.2.1143.900.1";
  int series_number = 5;
  std::string description = "cine sax";
  int rows = 8, cols = 6;
  Vec3 row_dir{1, 0, 0}, col_dir{0, 1, 0};
  Vec3 origin{-10, -20, 30};
  double spacing_row = 1.25, spacing_col = 1.5;
  double rr = 900;  // NominalInterval, 0 = omit
  double slope = 1, intercept = 0;
  bool write_ipp = true, write_trigger = true;
};

// Pixel value at (i, j) of slice k, phase p: unique per image so order mistakes show.
Uint16 synth_pixel(int i, int j, int k, int p) {
  return static_cast<Uint16>(1000 * p + 100 * k + 10 * j + i);
}

void write_synth(const fs::path& file, const Synth& s, int k, double pos_mm, int p,
                 double trigger_ms, int instance,
                 E_TransferSyntax xfer = EXS_LittleEndianExplicit) {
  DcmFileFormat ff;
  DcmDataset* d = ff.getDataset();
  const Vec3 n = cross(s.row_dir, s.col_dir);
  const Vec3 ipp = s.origin + n * pos_mm;
  char buf[256];
  d->putAndInsertString(DCM_SOPClassUID, UID_MRImageStorage);
  std::snprintf(buf, sizeof buf, "%s.%d.%d", s.series_uid.c_str(), k + 1, p + 1);
  d->putAndInsertString(DCM_SOPInstanceUID, buf);
  d->putAndInsertString(DCM_SeriesInstanceUID, s.series_uid.c_str());
  d->putAndInsertString(DCM_StudyInstanceUID, "1.2.826.0.1.3680043.2.1143.900");
  d->putAndInsertString(DCM_Modality, "MR");
  d->putAndInsertString(DCM_Manufacturer, "SynthCo");
  d->putAndInsertString(DCM_SeriesDescription, s.description.c_str());
  d->putAndInsertString(DCM_SeriesNumber, std::to_string(s.series_number).c_str());
  d->putAndInsertString(DCM_InstanceNumber, std::to_string(instance).c_str());
  d->putAndInsertString(DCM_PatientPosition, "HFS");
  d->putAndInsertString(DCM_PatientName, "Synth^Corpus");
  d->putAndInsertString(DCM_PatientID, "SYNTH1");
  d->putAndInsertString(DCM_StudyDate, "20260101");
  d->putAndInsertString(DCM_StudyTime, "120000");
  d->putAndInsertString(DCM_StudyID, "1");
  if (s.write_ipp) {
    std::snprintf(buf, sizeof buf, "%.10g\\%.10g\\%.10g", ipp.x, ipp.y, ipp.z);
    d->putAndInsertString(DCM_ImagePositionPatient, buf);
  }
  std::snprintf(buf, sizeof buf, "%.10g\\%.10g\\%.10g\\%.10g\\%.10g\\%.10g", s.row_dir.x,
                s.row_dir.y, s.row_dir.z, s.col_dir.x, s.col_dir.y, s.col_dir.z);
  d->putAndInsertString(DCM_ImageOrientationPatient, buf);
  std::snprintf(buf, sizeof buf, "%.10g\\%.10g", s.spacing_row, s.spacing_col);
  d->putAndInsertString(DCM_PixelSpacing, buf);
  d->putAndInsertString(DCM_SliceThickness, "6");
  if (s.write_trigger) d->putAndInsertString(DCM_TriggerTime, std::to_string(trigger_ms).c_str());
  if (s.rr > 0) d->putAndInsertString(DCM_NominalInterval, std::to_string(s.rr).c_str());
  std::snprintf(buf, sizeof buf, "12%02d%02d.%06d", (instance / 60) % 60, instance % 60, instance);
  d->putAndInsertString(DCM_AcquisitionTime, buf);
  if (s.slope != 1 || s.intercept != 0) {
    d->putAndInsertString(DCM_RescaleSlope, std::to_string(s.slope).c_str());
    d->putAndInsertString(DCM_RescaleIntercept, std::to_string(s.intercept).c_str());
  }
  d->putAndInsertUint16(DCM_SamplesPerPixel, 1);
  d->putAndInsertString(DCM_PhotometricInterpretation, "MONOCHROME2");
  d->putAndInsertUint16(DCM_Rows, static_cast<Uint16>(s.rows));
  d->putAndInsertUint16(DCM_Columns, static_cast<Uint16>(s.cols));
  d->putAndInsertUint16(DCM_BitsAllocated, 16);
  d->putAndInsertUint16(DCM_BitsStored, 16);
  d->putAndInsertUint16(DCM_HighBit, 15);
  d->putAndInsertUint16(DCM_PixelRepresentation, 0);
  std::vector<Uint16> px(static_cast<std::size_t>(s.rows * s.cols));
  for (int j = 0; j < s.rows; ++j)
    for (int i = 0; i < s.cols; ++i)
      px[static_cast<std::size_t>(j * s.cols + i)] = synth_pixel(i, j, k, p);
  d->putAndInsertUint16Array(DCM_PixelData, px.data(), static_cast<unsigned long>(px.size()));
  if (xfer != EXS_LittleEndianExplicit && DcmXfer(xfer).isEncapsulated()) {
    ensure_dicom_codecs();
    REQUIRE(d->chooseRepresentation(xfer, nullptr).good());
  }
  REQUIRE(ff.saveFile(file.c_str(), xfer).good());
}

// Writes slices x phases of `s` into dir; names in acquisition order unless shuffled.
void write_series(const fs::path& dir, const Synth& s, int slices, int phases, double step = 6.0,
                  bool shuffle = false) {
  fs::create_directories(dir);
  std::vector<int> ids(static_cast<std::size_t>(slices * phases));
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<int>(i);
  if (shuffle) std::shuffle(ids.begin(), ids.end(), std::mt19937(5));
  for (int k = 0; k < slices; ++k)
    for (int p = 0; p < phases; ++p) {
      const int n = k * phases + p;
      char name[64];
      std::snprintf(name, sizeof name, shuffle ? "x%03d" : "img%03d.dcm",
                    ids[static_cast<std::size_t>(n)]);
      // Shuffled names also get instance numbers that run against the slice order.
      const int instance = shuffle ? slices * phases - n : n + 1;
      write_synth(dir / name, s, k, k * step, p, p * s.rr / phases, instance);
    }
}

std::vector<AssembledSeries> assemble_dir(const fs::path& dir, DicomScan* scan_out = nullptr) {
  DicomScan scan = scan_dicom(dir);
  auto r = assemble_series(scan.frames);
  if (scan_out) *scan_out = std::move(scan);
  return r;
}

std::string all_messages(const AssembledSeries& s) {
  std::string m;
  for (const auto& e : s.errors) m += "error: " + e + "\n";
  for (const auto& w : s.warnings) m += "warning: " + w + "\n";
  return m;
}

}  // namespace

// ---- phantom round trip ----------------------------------------------------------------------

TEST_CASE("phantom DICOM round trip: geometry, timing and voxels equal the truth",
          "[dicom][phantom]") {
  for (bool oblique : {false, true}) {
    phantom::PhantomOptions o;
    o.phases = 4;
    o.matrix = 96;
    o.slices = 10;
    o.oblique = oblique;
    o.contrast = oblique ? "unenhanced" : "enhanced";
    const phantom::HeartModel model(o);
    const fs::path out = test::temp_dir(oblique ? "phantom_rt_oblique" : "phantom_rt");
    const PhantomWriteResult w = write_phantom(model, out);
    CHECK(w.files == 40);
    CHECK(fs::exists(out / "truth.json"));
    CHECK(fs::is_directory(out / "dicom"));
    // No temporary folder is left behind.
    int entries = 0;
    for (const auto& e : fs::directory_iterator(out))
      entries += (e.path().filename().string()[0] == '.');
    CHECK(entries == 0);
    // truth.json reproduces the model.
    const auto truth = nlohmann::ordered_json::parse(test::read_text(out / "truth.json"));
    const auto again = phantom::HeartModel::from_truth(truth);

    DicomScan scan;
    auto series = assemble_dir(out / "dicom", &scan);
    REQUIRE(series.size() == 1);
    const AssembledSeries& s = series.front();
    INFO(all_messages(s));
    CHECK(s.errors.empty());
    CHECK(s.warnings.empty());
    CHECK(s.complete());
    CHECK(s.phase_count() == 4);
    CHECK(s.slice_count() == 10);
    CHECK(s.phase_source == "TriggerTime (0018,1060)");
    const auto vols = load_volumes(s);
    REQUIRE(vols.size() == 4);
    for (int p = 0; p < 4; ++p) {
      const Volume& v = vols[static_cast<std::size_t>(p)];
      CHECK(max_abs_diff(v.geom.index_to_patient, again.geometry().index_to_patient) < 1e-6);
      CHECK(v.geom.size == model.geometry().size);
      CHECK(v.cine.trigger_time_ms == Approx(model.trigger_time_ms(p)).margin(1e-6));
      CHECK(v.cine.phase_index == p);
      CHECK(v.cine.phase_count == 4);
      CHECK(v.cine.nominal_interval_ms ==
            std::round(model.nominal_interval_ms()));  // IS: integer ms
      CHECK(v.cine.cardiac_number_of_images == 4);
      CHECK(v.cine.heart_rate_bpm == Approx(70));
      CHECK(v.cine.patient_position == "HFS");
      CHECK(v.cine.modality == "MR");
      CHECK(v.cine.manufacturer == "cathflow");
      CHECK(v.cine.series_uid == s.series_uid);
      const Volume r = phantom::render_phase(model, p);
      REQUIRE(r.voxels.size() == v.voxels.size());
      CHECK(r.voxels == v.voxels);
    }
  }
}

TEST_CASE("phantom at 1 mm: thresholded LV blood pool within 3 % of truth in every phase",
          "[dicom][phantom]") {
  phantom::PhantomOptions o;
  o.phases = 10;
  o.matrix = 128;
  o.slices = 88;
  o.spacing = {1, 1, 1};
  const phantom::HeartModel model(o);
  const fs::path out = test::temp_dir("phantom_1mm");
  write_phantom(model, out);
  auto series = assemble_dir(out / "dicom");
  REQUIRE(series.size() == 1);
  const auto vols = load_volumes(series.front());
  REQUIRE(vols.size() == 10);
  const auto sig = phantom::tissue_signals("enhanced");
  const float level = static_cast<float>(0.5 * (sig.lv_blood + sig.lv_wall));
  for (int p = 0; p < 10; ++p) {
    const Volume& v = vols[static_cast<std::size_t>(p)];
    const auto& g = v.geom;
    // Flood fill (6-connected) of voxels above the level from the LV centre.
    const Vec3 c = inverse(g.index_to_patient)
                       .transform_point(model.to_patient(model.shape(p).lv_blood.centre));
    const int ci = int(std::lround(c.x)), cj = int(std::lround(c.y)), ck = int(std::lround(c.z));
    std::vector<std::uint8_t> seen(g.voxel_count(), 0);
    std::vector<std::array<int, 3>> stack{{ci, cj, ck}};
    REQUIRE(v.at(ci, cj, ck) > level);
    std::size_t count = 0;
    while (!stack.empty()) {
      auto [i, j, k] = stack.back();
      stack.pop_back();
      if (i < 0 || j < 0 || k < 0 || i >= g.size[0] || j >= g.size[1] || k >= g.size[2]) continue;
      const std::size_t idx = g.index(i, j, k);
      if (seen[idx] || v.voxels[idx] <= level) continue;
      seen[idx] = 1;
      ++count;
      for (auto d :
           {std::array<int, 3>{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}})
        stack.push_back({i + d[0], j + d[1], k + d[2]});
    }
    const double ml = count * g.spacing[0] * g.spacing[1] * g.spacing[2] / 1000.0;
    INFO("phase " << p << ": thresholded " << ml << " ml, truth " << model.lv_volume_ml(p)
                  << " ml");
    CHECK(std::abs(ml / model.lv_volume_ml(p) - 1) < 0.03);
    // The noise-free partial-volume fractions integrate to the truth closely.
    const auto frac = phantom::lv_blood_fraction(model, p);
    double sum = 0;
    for (float f : frac) sum += f;
    CHECK(std::abs(sum / 1000.0 / model.lv_volume_ml(p) - 1) < 0.005);
  }
}

// ---- real data -------------------------------------------------------------------------------

TEST_CASE("pydicom MR_small variants load to identical pixels", "[dicom][shared]") {
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "dicom/pydicom");
  auto load_one = [](const fs::path& f) {
    auto series = assemble_series(scan_dicom(f).frames);
    REQUIRE(series.size() == 1);
    return load_volumes(series.front());
  };
  const auto ref = load_one(dir / "MR_small.dcm");
  REQUIRE(ref.size() == 1);
  CHECK(ref[0].geom.size == std::array<int, 3>{64, 64, 1});
  CHECK(ref[0].geom.spacing[0] == Approx(0.3125));
  float mn = 1e9f, mx = -1e9f;
  for (float x : ref[0].voxels) {
    mn = std::min(mn, x);
    mx = std::max(mx, x);
  }
  CHECK(mx > mn);
  for (const char* name : {"MR_small_implicit.dcm", "MR_small_bigendian.dcm", "MR_small_RLE.dcm",
                           "MR_small_jpeg_ls_lossless.dcm"}) {
    INFO(name);
    const auto v = load_one(dir / name);
    REQUIRE(v.size() == 1);
    CHECK(v[0].voxels == ref[0].voxels);
    CHECK(max_abs_diff(v[0].geom.index_to_patient, ref[0].geom.index_to_patient) < 1e-9);
  }
  // JPEG 2000: a clear error naming the file and the transfer syntax.
  try {
    load_one(dir / "MR_small_jp2klossless.dcm");
    FAIL("JPEG 2000 must not decode");
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    CHECK_THAT(m, Catch::Contains("MR_small_jp2klossless.dcm") && Catch::Contains("JPEG 2000") &&
                      Catch::Contains("1.2.840.10008.1.2.4.90"));
  }
  // Truncated: skipped with a warning naming it, or an error when strict.
  const DicomScan scan = scan_dicom(dir / "MR_truncated.dcm");
  CHECK(scan.unreadable == 1);
  CHECK(scan.not_dicom == 0);
  REQUIRE(scan.warnings.size() == 1);
  CHECK_THAT(scan.warnings[0], Catch::Contains("MR_truncated.dcm") && Catch::Contains("truncated"));
  DicomScanOptions strict;
  strict.strict = true;
  CHECK_THROWS_WITH(scan_dicom(dir / "MR_truncated.dcm", strict),
                    Catch::Contains("MR_truncated.dcm"));
  // The folder as a whole: the ECG waveform is a non-image object, the broken files are reported.
  const DicomScan all = scan_dicom(dir);
  CHECK(all.non_image == 1);
  CHECK(all.unreadable == 1);
}

TEST_CASE("rvsc-p09: one series, 3 slice positions, slice with 20 phases usable alone",
          "[dicom][shared]") {
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "dicom/rvsc-p09");
  DicomScan scan;
  auto series = assemble_dir(dir, &scan);
  REQUIRE(series.size() == 1);
  const AssembledSeries& s = series.front();
  INFO(all_messages(s));
  CHECK(s.frames.size() == 24);
  CHECK(s.slice_count() == 3);
  CHECK(s.phase_count() == 20);
  CHECK(!s.complete());
  const auto per_slice = s.frames_per_slice();
  const int full =
      static_cast<int>(std::find(per_slice.begin(), per_slice.end(), 20) - per_slice.begin());
  REQUIRE(full < 3);
  CHECK(s.phase_trigger_ms.front() == Approx(0));
  CHECK(s.phase_trigger_ms.back() == Approx(926.25));
  CHECK(s.phase_trigger_ms[7] == Approx(341.25));  // the full slice's time, not a mix with 322
  // The incomplete phases of the other slices are reported.
  REQUIRE(!s.errors.empty());
  const std::string err = s.errors.back();
  CHECK_THAT(err, Catch::Contains("phases with different slice counts") &&
                      Catch::Contains("has 2 of them"));
  CHECK_THROWS_WITH(load_volumes(s), Catch::Contains("phases with different slice counts"));
  // Slice with 20 phases on its own: 2-D + time.
  LoadOptions lo;
  lo.slice = full;
  const auto vols = load_volumes(s, lo);
  REQUIRE(vols.size() == 20);
  CHECK(vols[0].geom.size == std::array<int, 3>{216, 256, 1});  // 216 columns x 256 rows
  CHECK(vols[0].geom.spacing[0] == Approx(0.7014).epsilon(1e-3));
  CHECK(vols[19].cine.trigger_time_ms == Approx(926.25));
  CHECK(vols[0].cine.manufacturer.find("SIEMENS") != std::string::npos);
  // The ES image of slice 3 (TriggerTime 322) lands on the nearest phase of the full slice.
  for (int k = 0; k < 3; ++k) {
    if (k == full) continue;
    CHECK(per_slice[static_cast<std::size_t>(k)] == 2);
  }
}

// ---- the corpus of broken inputs -------------------------------------------------------------

TEST_CASE("corpus: shuffled file names and instance numbers do not change the order",
          "[dicom][corpus]") {
  const fs::path base = test::temp_dir("corpus_shuffle");
  Synth s;
  write_series(base / "ordered", s, 5, 3);
  write_series(base / "shuffled", s, 5, 3, 6.0, true);
  const auto a = assemble_dir(base / "ordered");
  const auto b = assemble_dir(base / "shuffled");
  REQUIRE(a.size() == 1);
  REQUIRE(b.size() == 1);
  CHECK(b[0].errors.empty());
  const auto va = load_volumes(a[0]);
  const auto vb = load_volumes(b[0]);
  REQUIRE(vb.size() == 3);
  for (int p = 0; p < 3; ++p) {
    CHECK(va[static_cast<std::size_t>(p)].voxels == vb[static_cast<std::size_t>(p)].voxels);
    // Voxel (i, j, k) of phase p is the synthetic pixel of slice k, phase p.
    const Volume& v = vb[static_cast<std::size_t>(p)];
    CHECK(v.at(2, 3, 4) == synth_pixel(2, 3, 4, p));
    CHECK(v.at(5, 7, 0) == synth_pixel(5, 7, 0, p));
  }
  // Geometry: the origin is the lowest slice, the step is +6 mm along the normal.
  const auto& g = vb[0].geom;
  CHECK(norm(g.to_patient({0, 0, 0}) - s.origin) < 1e-9);
  CHECK(g.spacing[0] == Approx(1.5));  // column spacing = PixelSpacing[1]
  CHECK(g.spacing[1] == Approx(1.25));
  CHECK(g.spacing[2] == Approx(6.0));
  CHECK(norm(g.to_patient({1, 0, 0}) - (s.origin + Vec3{1.5, 0, 0})) < 1e-9);
  CHECK(norm(g.to_patient({0, 1, 0}) - (s.origin + Vec3{0, 1.25, 0})) < 1e-9);
}

TEST_CASE("corpus: mixed series are grouped, the largest is picked, selectors work",
          "[dicom][corpus]") {
  const fs::path base = test::temp_dir("corpus_mixed");
  Synth a, b;
  b.series_uid = "1.2.826.0.1.3680043.2.1143.900.2";
  b.series_number = 7;
  b.description = "localizer";
  write_series(base, a, 4, 3);
  write_series(base / "sub", b, 2, 1);
  const auto all = assemble_dir(base);
  REQUIRE(all.size() == 2);
  CHECK(select_series(all, "").series_uid == a.series_uid);
  CHECK(select_series(all, "7").series_uid == b.series_uid);
  CHECK(select_series(all, "LOCAL").series_uid == b.series_uid);
  CHECK(select_series(all, b.series_uid).series_number == 7);
  CHECK_THROWS_WITH(select_series(all, "nothing"),
                    Catch::Contains("no series matches 'nothing'") && Catch::Contains("localizer"));
  CHECK(all[0].complete());
  CHECK(all[1].complete());
}

TEST_CASE("corpus: missing ImagePositionPatient names the file and the tag", "[dicom][corpus]") {
  const fs::path base = test::temp_dir("corpus_noipp");
  Synth s;
  write_series(base, s, 3, 2);
  Synth bad = s;
  bad.write_ipp = false;
  write_synth(base / "img001.dcm", bad, 0, 0, 1, 450, 2);  // overwrite one file
  const auto all = assemble_dir(base);
  REQUIRE(all.size() == 1);
  REQUIRE(!all[0].errors.empty());
  CHECK_THAT(all[0].errors[0], Catch::Contains("missing ImagePositionPatient (0020,0032)") &&
                                   Catch::Contains("img001.dcm") && Catch::Contains("1 of 6"));
  CHECK_THROWS_WITH(load_volumes(all[0]), Catch::Contains("ImagePositionPatient"));
}

TEST_CASE("corpus: duplicate positions are reported with both files", "[dicom][corpus]") {
  const fs::path base = test::temp_dir("corpus_dup");
  Synth s;
  write_series(base, s, 3, 2);
  Synth copy = s;
  copy.series_uid = s.series_uid;  // same series, another SOP instance at an occupied place
  write_synth(base / "extra.dcm", copy, 7, 6.0, 1, 450, 99);
  const auto all = assemble_dir(base);
  REQUIRE(all.size() == 1);
  const std::string m = all_messages(all[0]);
  CHECK_THAT(m, Catch::Contains("duplicate positions") && Catch::Contains("extra.dcm") &&
                    Catch::Contains("img003.dcm") && Catch::Contains("slice position 36 mm"));
  CHECK_THROWS_WITH(load_volumes(all[0]), Catch::Contains("duplicate positions"));
  // An identical copy (same SOPInstanceUID) is skipped with a warning instead.
  fs::copy_file(base / "img000.dcm", base / "copy_of_img000.dcm");
  fs::remove(base / "extra.dcm");
  const auto again = assemble_dir(base);
  CHECK(again[0].errors.empty());
  CHECK_THAT(all_messages(again[0]),
             Catch::Contains("duplicate copies skipped") && Catch::Contains("copy_of_img000.dcm"));
}

TEST_CASE("corpus: mixed orientations, uneven spacing, incomplete phases", "[dicom][corpus]") {
  {
    const fs::path base = test::temp_dir("corpus_orient");
    Synth s;
    write_series(base, s, 3, 1);
    Synth tilted = s;
    tilted.row_dir = normalized(Vec3{1, 0, 0.2});
    write_synth(base / "img001.dcm", tilted, 1, 6.0, 0, 0, 2);
    const auto all = assemble_dir(base);
    CHECK_THAT(all_messages(all[0]),
               Catch::Contains("mixed orientations") && Catch::Contains("img001.dcm"));
  }
  {
    const fs::path base = test::temp_dir("corpus_spacing");
    Synth s;
    fs::create_directories(base);
    const double pos[] = {0, 6, 12, 20, 26};
    for (int k = 0; k < 5; ++k)
      write_synth(base / ("s" + std::to_string(k) + ".dcm"), s, k, pos[k], 0, 0, k + 1);
    const auto all = assemble_dir(base);
    REQUIRE(all.size() == 1);
    CHECK(all[0].errors.empty());
    CHECK_THAT(all_messages(all[0]),
               Catch::Contains("non-uniform slice spacing") && Catch::Contains("6, 6, 8, 6"));
    CHECK(load_volumes(all[0]).size() == 1);  // a warning, not an error
  }
  {
    const fs::path base = test::temp_dir("corpus_incomplete");
    Synth s;
    write_series(base, s, 3, 4);
    fs::remove(base / "img005.dcm");  // slice 1, phase 1
    fs::remove(base / "img011.dcm");  // slice 2, phase 3
    const auto all = assemble_dir(base);
    REQUIRE(all.size() == 1);
    REQUIRE(!all[0].errors.empty());
    const std::string m = all[0].errors.back();
    CHECK_THAT(m, Catch::Contains("phases with different slice counts") &&
                      Catch::Contains("slice 2 (position 36 mm) has 3 of them (phases 0,2,3)") &&
                      Catch::Contains("slice 3 (position 42 mm) has 3 of them (phases 0,1,2)") &&
                      Catch::Contains("slices per phase: 3,2,3,2"));
    LoadOptions lo;
    lo.slice = 0;
    CHECK(load_volumes(all[0], lo).size() == 4);
  }
}

TEST_CASE("corpus: trigger times counted from the first trigger", "[dicom][corpus]") {
  const fs::path base = test::temp_dir("corpus_cumulative");
  Synth s;
  s.rr = 800;
  fs::create_directories(base);
  // 3 slices x 4 phases, each slice acquired in its own heartbeat, trigger counting on.
  int inst = 1;
  for (int k = 0; k < 3; ++k)
    for (int p = 0; p < 4; ++p, ++inst)
      write_synth(base / ("f" + std::to_string(inst) + ".dcm"), s, k, 6.0 * k, p,
                  k * 800.0 + p * 200.0, inst);
  auto all = assemble_dir(base);
  REQUIRE(all.size() == 1);
  INFO(all_messages(all[0]));
  CHECK(all[0].errors.empty());
  CHECK_THAT(all[0].phase_source, Catch::Contains("position within the cycle"));
  CHECK(all[0].phase_count() == 4);
  CHECK(all[0].phase_trigger_ms[3] == Approx(600));
  auto v = load_volumes(all[0]);
  CHECK(v[2].at(1, 1, 2) == synth_pixel(1, 1, 2, 2));
  // Without the RR interval: acquisition order.
  const fs::path base2 = test::temp_dir("corpus_cumulative_norr");
  s.rr = 0;
  fs::create_directories(base2);
  inst = 1;
  for (int k = 0; k < 3; ++k)
    for (int p = 0; p < 4; ++p, ++inst)
      write_synth(base2 / ("f" + std::to_string(inst) + ".dcm"), s, k, 6.0 * k, p,
                  k * 1900.0 + p * 700.0, inst);
  all = assemble_dir(base2);
  INFO(all_messages(all[0]));
  CHECK(all[0].errors.empty());
  CHECK_THAT(all[0].phase_source, Catch::Contains("acquisition order"));
  v = load_volumes(all[0]);
  REQUIRE(v.size() == 4);
  CHECK(v[3].at(0, 0, 1) == synth_pixel(0, 0, 1, 3));
}

TEST_CASE("corpus: corrupt, non-DICOM and non-image files are skipped and counted",
          "[dicom][corpus]") {
  const fs::path base = test::temp_dir("corpus_corrupt");
  Synth s;
  write_series(base, s, 2, 2);
  {  // a truncated copy of a good file
    const std::string bytes = test::read_text(base / "img000.dcm");
    std::ofstream(base / "cut.dcm", std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  {  // garbage after a valid preamble
    std::string junk(128, '\0');
    junk += "DICM";
    for (int i = 0; i < 300; ++i) junk.push_back(static_cast<char>((i * 37) & 0xFF));
    std::ofstream(base / "junk.dcm", std::ios::binary) << junk;
  }
  std::ofstream(base / "notes.txt") << "not DICOM\n";
  {  // a DICOM object without pixels
    DcmFileFormat ff;
    ff.getDataset()->putAndInsertString(DCM_SOPClassUID, UID_BasicTextSRStorage);
    ff.getDataset()->putAndInsertString(DCM_SOPInstanceUID, "1.2.3.4.5");
    ff.getDataset()->putAndInsertString(DCM_Modality, "SR");
    REQUIRE(ff.saveFile((base / "report.dcm").c_str(), EXS_LittleEndianExplicit).good());
  }
  const DicomScan scan = scan_dicom(base);
  CHECK(scan.non_image == 1);
  CHECK(scan.unreadable == 2);
  std::string w;
  for (const auto& x : scan.warnings) w += x + "\n";
  CHECK_THAT(
      w, Catch::Contains("cut.dcm") && Catch::Contains("junk.dcm") && Catch::Contains("skipped"));
  CHECK_THAT(w, !Catch::Contains("notes.txt"));
  const auto all = assemble_series(scan.frames);
  REQUIRE(all.size() == 1);
  CHECK(all[0].complete());
  DicomScanOptions strict;
  strict.strict = true;
  CHECK_THROWS_WITH(scan_dicom(base, strict), Catch::Contains("corrupt or truncated"));
  CHECK_THROWS_WITH(scan_dicom(base / "missing"), Catch::Contains("does not exist"));
  // In-memory parsing never crashes on garbage.
  std::mt19937 rng(1);
  for (int i = 0; i < 200; ++i) {
    std::string bytes = test::read_text(base / "img001.dcm");
    for (int k = 0; k < 20; ++k) bytes[rng() % bytes.size()] = static_cast<char>(rng());
    bytes.resize(rng() % bytes.size());
    try {
      auto fr = parse_dicom_buffer(bytes.data(), bytes.size(), "fuzz");
      assemble_series(fr);
    } catch (const std::exception&) {
    }
  }
}

TEST_CASE("corpus: rescale slope and intercept are applied", "[dicom][corpus]") {
  const fs::path base = test::temp_dir("corpus_rescale");
  Synth s;
  s.slope = 0.5;
  s.intercept = -100;
  write_series(base, s, 2, 1);
  const auto v = load_volumes(assemble_dir(base)[0]);
  CHECK(v[0].at(3, 2, 1) == Approx(synth_pixel(3, 2, 1, 0) * 0.5 - 100));
}

TEST_CASE("compressed transfer syntaxes decode to the same voxels", "[dicom][codecs]") {
  const fs::path base = test::temp_dir("corpus_xfer");
  Synth s;
  s.rows = 16;
  s.cols = 12;
  for (auto [name, x] : {std::pair{"le", EXS_LittleEndianExplicit},
                         {"ile", EXS_LittleEndianImplicit},
                         {"be", EXS_BigEndianExplicit},
                         {"rle", EXS_RLELossless},
                         {"jpegll", EXS_JPEGProcess14SV1},
                         {"jpegls", EXS_JPEGLSLossless}}) {
    fs::create_directories(base / name);
    for (int k = 0; k < 3; ++k)
      for (int p = 0; p < 2; ++p)
        write_synth(base / name / ("i" + std::to_string(k * 2 + p) + ".dcm"), s, k, k * 6.0, p,
                    p * 450.0, k * 2 + p + 1, x);
  }
  const auto ref = load_volumes(assemble_dir(base / "le")[0]);
  for (const char* name : {"ile", "be", "rle", "jpegll", "jpegls"}) {
    INFO(name);
    const auto all = assemble_dir(base / name);
    REQUIRE(all.size() == 1);
    const auto v = load_volumes(all[0]);
    REQUIRE(v.size() == 2);
    CHECK(v[0].voxels == ref[0].voxels);
    CHECK(v[1].voxels == ref[1].voxels);
  }
}

TEST_CASE("enhanced multi-frame MR is sorted from its functional groups", "[dicom][enhanced]") {
  // 3 slices x 2 phases in one file, frames stored in a scrambled order.
  const fs::path dir = test::temp_dir("enhanced");
  Synth s;
  DcmFileFormat ff;
  DcmDataset* d = ff.getDataset();
  d->putAndInsertString(DCM_SOPClassUID, UID_EnhancedMRImageStorage);
  d->putAndInsertString(DCM_SOPInstanceUID, "1.2.826.0.1.3680043.2.1143.901.1");
  d->putAndInsertString(DCM_SeriesInstanceUID, "1.2.826.0.1.3680043.2.1143.901");
  d->putAndInsertString(DCM_Modality, "MR");
  d->putAndInsertString(DCM_SeriesNumber, "3");
  d->putAndInsertString(DCM_NumberOfFrames, "6");
  d->putAndInsertUint16(DCM_SamplesPerPixel, 1);
  d->putAndInsertString(DCM_PhotometricInterpretation, "MONOCHROME2");
  d->putAndInsertUint16(DCM_Rows, static_cast<Uint16>(s.rows));
  d->putAndInsertUint16(DCM_Columns, static_cast<Uint16>(s.cols));
  d->putAndInsertUint16(DCM_BitsAllocated, 16);
  d->putAndInsertUint16(DCM_BitsStored, 12);
  d->putAndInsertUint16(DCM_HighBit, 11);
  d->putAndInsertUint16(DCM_PixelRepresentation, 0);
  DcmItem* shared = nullptr;
  REQUIRE(d->findOrCreateSequenceItem(DCM_SharedFunctionalGroupsSequence, shared, 0).good());
  DcmItem* it = nullptr;
  shared->findOrCreateSequenceItem(DCM_PlaneOrientationSequence, it, 0);
  it->putAndInsertString(DCM_ImageOrientationPatient, "1\\0\\0\\0\\1\\0");
  shared->findOrCreateSequenceItem(DCM_PixelMeasuresSequence, it, 0);
  it->putAndInsertString(DCM_PixelSpacing, "1.25\\1.5");
  it->putAndInsertString(DCM_SliceThickness, "6");
  shared->findOrCreateSequenceItem(DCM_PixelValueTransformationSequence, it, 0);
  it->putAndInsertString(DCM_RescaleSlope, "2");
  it->putAndInsertString(DCM_RescaleIntercept, "1");
  const int order[6][2] = {{2, 1}, {0, 0}, {1, 1},
                           {2, 0}, {0, 1}, {1, 0}};  // (slice, phase) per frame
  std::vector<Uint16> px;
  for (int f = 0; f < 6; ++f) {
    const int k = order[f][0], p = order[f][1];
    DcmItem* pf = nullptr;
    REQUIRE(d->findOrCreateSequenceItem(DCM_PerFrameFunctionalGroupsSequence, pf, f).good());
    pf->findOrCreateSequenceItem(DCM_PlanePositionSequence, it, 0);
    const std::string ipp = "-10\\-20\\" + std::to_string(30 + 6 * k);
    it->putAndInsertString(DCM_ImagePositionPatient, ipp.c_str());
    pf->findOrCreateSequenceItem(DCM_CardiacSynchronizationSequence, it, 0);
    it->putAndInsertString(DCM_NominalCardiacTriggerDelayTime, std::to_string(p * 400.0).c_str());
    it->putAndInsertString(DCM_RRIntervalTimeNominal, "800");
    pf->findOrCreateSequenceItem(DCM_FrameContentSequence, it, 0);
    const Uint32 dims[2] = {static_cast<Uint32>(k + 1), static_cast<Uint32>(p + 1)};
    it->putAndInsertUint32Array(DCM_DimensionIndexValues, dims, 2);
    for (int j = 0; j < s.rows; ++j)
      for (int i = 0; i < s.cols; ++i)
        px.push_back(static_cast<Uint16>(synth_pixel(i, j, k, p) % 4096));
  }
  d->putAndInsertUint16Array(DCM_PixelData, px.data(), static_cast<unsigned long>(px.size()));
  REQUIRE(ff.saveFile((dir / "enhanced.dcm").c_str(), EXS_LittleEndianExplicit).good());

  const auto all = assemble_dir(dir);
  REQUIRE(all.size() == 1);
  const AssembledSeries& a = all[0];
  INFO(all_messages(a));
  CHECK(a.enhanced);
  CHECK(a.errors.empty());
  CHECK(a.phase_count() == 2);
  CHECK(a.slice_count() == 3);
  CHECK_THAT(a.phase_source, Catch::Contains("NominalCardiacTriggerDelayTime"));
  CHECK(a.nominal_interval_ms == Approx(800));
  const auto v = load_volumes(a);
  REQUIRE(v.size() == 2);
  CHECK(v[1].cine.trigger_time_ms == Approx(400));
  for (int k = 0; k < 3; ++k)
    for (int p = 0; p < 2; ++p)
      CHECK(v[static_cast<std::size_t>(p)].at(4, 5, k) ==
            Approx(2.0 * (synth_pixel(4, 5, k, p) % 4096) + 1));
  CHECK(v[0].geom.spacing[2] == Approx(6));
  CHECK(norm(v[0].geom.to_patient({0, 0, 0}) - Vec3{-10, -20, 30}) < 1e-9);
}

TEST_CASE("DICOMDIR input follows its references", "[dicom][dicomdir]") {
  const fs::path base = test::temp_dir("dicomdir");
  Synth s;
  fs::create_directories(base / "IMAGES");
  int n = 0;
  for (int k = 0; k < 3; ++k)
    for (int p = 0; p < 2; ++p, ++n) {
      char name[16];
      std::snprintf(name, sizeof name, "IM%06d", n);
      write_synth(base / "IMAGES" / name, s, k, 6.0 * k, p, p * 450.0, n + 1);
    }
  // A stray image NOT referenced by the DICOMDIR must be ignored.
  Synth other = s;
  other.series_uid = "1.2.826.0.1.3680043.2.1143.900.77";
  write_synth(base / "stray.dcm", other, 0, 0, 0, 0, 1);
  const auto r = test::run_command("cd " + test::shell_quote(base.string()) +
                                   " && dcmmkdir --recurse --invent IMAGES 2>&1");
  if (r.exit_code != 0) {
    WARN("skipped: dcmmkdir failed: " << r.output);
    return;
  }
  const DicomScan scan = scan_dicom(base / "DICOMDIR");
  CHECK(scan.input_kind == "DICOMDIR");
  const auto all = assemble_series(scan.frames);
  REQUIRE(all.size() == 1);
  CHECK(all[0].frames.size() == 6);
  CHECK(all[0].complete());
  // The folder holding the DICOMDIR is read through it as well.
  CHECK(scan_dicom(base).input_kind == "DICOMDIR");
}

TEST_CASE("Sunnybrook SCD0000101: classic MR objects with an empty per-frame group sequence",
          "[dicom][shared]") {
  // OsiriX exports: MR Image Storage with all geometry at the top level and a Per-Frame
  // Functional Groups Sequence of one empty item, which must not make them "enhanced".
  CATHFLOW_REQUIRE_SHARED_DATA(dir, "dicom/sunnybrook/SCD0000101/dicom");
  DicomScan scan;
  auto series = assemble_dir(dir, &scan);
  REQUIRE(series.size() == 1);
  const AssembledSeries& s = series.front();
  INFO(all_messages(s));
  CHECK(scan.frames.size() == 240);
  CHECK(!s.enhanced);
  for (const auto& f : s.frames) {
    CHECK(!f.enhanced);
    CHECK((f.has_position && f.has_orientation && f.has_spacing));
  }
  CHECK(s.errors.empty());
  CHECK(s.phase_count() == 20);
  CHECK(s.slice_count() == 12);
  CHECK(s.complete());
  CHECK(s.rows == 256);
  CHECK(s.cols == 256);
  CHECK(s.row_spacing == Approx(1.37).margin(0.01));
  CHECK(s.slice_step_mm == Approx(10).margin(0.1));
  CHECK(std::abs(norm(s.normal) - 1) < 1e-6);
  CHECK(s.nominal_interval_ms > 0);
  // Who and what, exactly as the files have them.
  CHECK(s.patient_name == "SCD0000101");
  CHECK(s.patient_id == "SCD0000101");
  CHECK(s.study_date == "20120000");
  const auto vols = load_volumes(s);
  REQUIRE(vols.size() == 20);
  CHECK(vols[0].geom.size == std::array<int, 3>{256, 256, 12});
  CHECK(vols[0].cine.patient_name == "SCD0000101");
  CHECK(vols[0].cine.patient_id == "SCD0000101");
  CHECK(vols[0].cine.study_date == "20120000");
  CHECK(vols[0].cine.nominal_interval_ms == s.nominal_interval_ms);
  for (std::size_t p = 1; p < vols.size(); ++p)
    CHECK(vols[p].cine.trigger_time_ms > vols[p - 1].cine.trigger_time_ms);
}

TEST_CASE("series bounds, centre and slice order in patient mm, in dicom-info's text and JSON",
          "[dicom][corpus]") {
  const fs::path base = test::temp_dir("corpus_bounds");
  Synth s;  // 6 columns x 8 rows, 1.5 x 1.25 mm, rows along +x, columns along +y
  write_series(base, s, 5, 2, 6.0);
  DicomScan scan;
  const auto series = assemble_dir(base, &scan);
  REQUIRE(series.size() == 1);
  const SeriesBounds b = series_bounds(series[0]);
  REQUIRE(b.valid);
  // Voxel centres: columns 0..5 x 1.5 mm, rows 0..7 x 1.25 mm, slices 0..4 x 6 mm along +z.
  const Vec3 far = s.origin + Vec3{5 * 1.5, 7 * 1.25, 4 * 6.0};
  CHECK(norm(b.min - s.origin) < 1e-9);
  CHECK(norm(b.max - far) < 1e-9);
  CHECK(norm(b.centre - (s.origin + far) / 2.0) < 1e-9);
  CHECK(norm(b.first_ipp - s.origin) < 1e-9);
  CHECK(norm(b.last_ipp - (s.origin + Vec3{0, 0, 24})) < 1e-9);
  CHECK(b.first_position == Approx(30));
  CHECK(b.last_position == Approx(54));
  CHECK(b.normal_direction == "+z (superior)");
  const std::string text = describe_scan(scan, series, {SeriesExtra{{"LV seed  (1, 2, 3)"}, {}}});
  CHECK_THAT(text, Catch::Contains("bounds (mm)  (-10.0, -20.0, 30.0) .. (-2.5, -11.2, 54.0)") &&
                       Catch::Contains("centre (mm)  (-6.2, -15.6, 42.0)") &&
                       Catch::Contains("apex->base or base->apex unknown") &&
                       Catch::Contains("first slice IPP (-10.0, -20.0, 30.0) at 30.0 mm") &&
                       Catch::Contains("LV seed  (1, 2, 3)"));
  const auto j = nlohmann::json::parse(
      describe_scan_json(scan, series, {SeriesExtra{{}, {{"lv_seed", R"({"slice": 2})"}}}}));
  const auto& js = j["series"][0];
  CHECK(js["bounds_mm"]["min"][2].get<double>() == Approx(30));
  CHECK(js["bounds_mm"]["max"][0].get<double>() == Approx(-2.5));
  CHECK(js["centre_mm"][1].get<double>() == Approx(-15.625));
  CHECK(js["slice_order"]["apex_to_base"] == "unknown");
  CHECK(js["slice_order"]["last_position_mm"].get<double>() == Approx(54));
  CHECK(js["lv_seed"]["slice"] == 2);
}
