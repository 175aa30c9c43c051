// Reading the C-arm geometry tags of an XA DICOM file with DCMTK (see xa_dicom.hpp).
#include "nodes/registration/xa_dicom.hpp"

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcitem.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

namespace cathflow::registration {

namespace {

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string tag_text(const DcmTagKey& k) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "(%04X,%04X)", k.getGroup(), k.getElement());
  return buf;
}

struct TagReader {
  DcmDataset* ds;
  std::string file;

  /// The value at `pos` as a number: nullopt when the tag is absent or empty; throws when it holds
  /// something that is not a finite number.
  std::optional<double> number(const DcmTagKey& key, const char* name, unsigned long pos = 0,
                               bool* nested = nullptr) const {
    OFString s;
    bool found_nested = false;
    OFCondition c = ds->findAndGetOFString(key, s, pos, OFFalse);
    if (c.bad() || s.empty()) {
      c = ds->findAndGetOFString(key, s, pos, OFTrue);
      found_nested = c.good() && !s.empty();
    }
    if (c.bad() || s.empty()) return std::nullopt;
    if (nested) *nested = found_nested;
    const std::string text(s.c_str());
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    while (end && *end == ' ') ++end;
    if (end == text.c_str() || (end && *end != '\0') || !std::isfinite(v))
      throw std::runtime_error(file + ": " + name + " " + tag_text(key) + " value " +
                               std::to_string(pos + 1) + ": expected a number, found \"" + text +
                               "\"");
    return v;
  }
};

}  // namespace

XaGeometryRead read_xa_geometry(const std::filesystem::path& path, const CArmGeometry& defaults) {
  const std::string file = path.string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw std::runtime_error(file + ": expected an XA DICOM file, found no such file");
  DcmFileFormat ff;
  const OFCondition st = ff.loadFile(file.c_str());
  if (st.bad())
    throw std::runtime_error(file + ": expected a DICOM file, DCMTK could not read it (" +
                             std::string(st.text()) + ")");
  DcmDataset* ds = ff.getDataset();
  XaGeometryRead out;
  out.geometry = defaults;
  OFString modality;
  if (ds->findAndGetOFString(DCM_Modality, modality).good()) out.modality = modality.c_str();
  if (out.modality != "XA" && out.modality != "RF")
    throw std::runtime_error(file +
                             ": Modality (0008,0060): expected XA or RF (an X-ray image "
                             "with C-arm positioner tags), found \"" +
                             out.modality + "\"");

  const TagReader r{ds, file};
  auto take = [&](const DcmTagKey& key, const char* name, double& target, const char* unit,
                  unsigned long pos = 0) {
    bool nested = false;
    if (auto v = r.number(key, name, pos, &nested)) {
      target = *v;
      out.from_file.push_back(std::string(name) + " " + tag_text(key) +
                              (pos ? " value " + std::to_string(pos + 1) : std::string()) + " = " +
                              num(*v) + (*unit ? std::string(" ") + unit : "") +
                              (nested ? " (inside a sequence)" : ""));
      return true;
    }
    return false;
  };
  auto defaulted = [&](const DcmTagKey& key, const char* name, double value, const char* unit) {
    out.defaulted.push_back(std::string(name) + " " + tag_text(key) + " absent: used " +
                            num(value) + (*unit ? std::string(" ") + unit : ""));
  };

  CArmGeometry& g = out.geometry;
  if (!take(DCM_PositionerPrimaryAngle, "Positioner Primary Angle", g.primary_angle_deg, "deg"))
    defaulted(DCM_PositionerPrimaryAngle, "Positioner Primary Angle", g.primary_angle_deg, "deg");
  if (!take(DCM_PositionerSecondaryAngle, "Positioner Secondary Angle", g.secondary_angle_deg,
            "deg"))
    defaulted(DCM_PositionerSecondaryAngle, "Positioner Secondary Angle", g.secondary_angle_deg,
              "deg");
  if (!take(DCM_DistanceSourceToDetector, "Distance Source to Detector", g.source_to_image_mm,
            "mm"))
    defaulted(DCM_DistanceSourceToDetector, "Distance Source to Detector", g.source_to_image_mm,
              "mm");
  if (!take(DCM_DistanceSourceToIsocenter, "Distance Source to Isocenter", g.source_to_isocentre_mm,
            "mm")) {
    if (take(DCM_DistanceSourceToPatient, "Distance Source to Patient", g.source_to_isocentre_mm,
             "mm")) {
      out.defaulted.push_back(
          "Distance Source to Isocenter (0018,9402) absent: used Distance Source to Patient "
          "(0018,1111) = " +
          num(g.source_to_isocentre_mm) + " mm (the distance to the table top; an approximation)");
    } else {
      defaulted(DCM_DistanceSourceToIsocenter, "Distance Source to Isocenter",
                g.source_to_isocentre_mm, "mm");
    }
  }
  // Imager Pixel Spacing: row spacing (v) first, then column spacing (u).
  double row_sp = g.pixel_spacing_mm[1], col_sp = g.pixel_spacing_mm[0];
  const bool has_row = take(DCM_ImagerPixelSpacing, "Imager Pixel Spacing (row)", row_sp, "mm", 0);
  const bool has_col =
      take(DCM_ImagerPixelSpacing, "Imager Pixel Spacing (column)", col_sp, "mm", 1);
  if (has_row && !has_col) col_sp = row_sp;  // one value: square pixels
  if (!has_row)
    out.defaulted.push_back("Imager Pixel Spacing (0018,1164) absent: used " + num(col_sp) + " x " +
                            num(row_sp) + " mm (column x row)");
  g.pixel_spacing_mm = {col_sp, row_sp};
  double rows = g.height, cols = g.width;
  if (!take(DCM_Rows, "Rows", rows, "")) defaulted(DCM_Rows, "Rows", rows, "");
  if (!take(DCM_Columns, "Columns", cols, "")) defaulted(DCM_Columns, "Columns", cols, "");
  if (rows < 1 || cols < 1 || rows > 65535 || cols > 65535 || rows != std::floor(rows) ||
      cols != std::floor(cols))
    throw std::runtime_error(file +
                             ": Rows/Columns (0028,0010)/(0028,0011): expected integers "
                             "1..65535, found " +
                             num(rows) + " x " + num(cols));
  if (g.width != static_cast<int>(cols) || g.height != static_cast<int>(rows))
    g.principal_point.reset();  // the default principal point belongs to the default size
  g.height = static_cast<int>(rows);
  g.width = static_cast<int>(cols);

  const auto problems = geometry_problems(g);
  if (!problems.empty()) {
    std::string msg =
        file + ": the C-arm geometry from the file's tags (and defaults) is unusable:";
    for (const auto& p : problems) msg += "\n  " + p;
    throw std::runtime_error(msg);
  }
  return out;
}

}  // namespace cathflow::registration
