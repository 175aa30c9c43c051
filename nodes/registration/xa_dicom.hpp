// nodes/registration/xa_dicom.hpp — C-arm geometry from an X-ray angiography DICOM file's tags
// (DCMTK; the pixel data is not decoded).
//
// Tags read (PS3.3 C.8.7.5 XA Positioner, C.8.7.1 X-Ray Acquisition):
//   (0018,1510) Positioner Primary Angle     -> primary_angle_deg (LAO +, RAO -)
//   (0018,1511) Positioner Secondary Angle   -> secondary_angle_deg (cranial +, caudal -)
//   (0018,1110) Distance Source to Detector  -> source_to_image_mm
//   (0018,9402) Distance Source to Isocenter -> source_to_isocentre_mm
//   (0018,1111) Distance Source to Patient   -> source_to_isocentre_mm when (0018,9402) is absent
//               (it is the distance to the table top, so this is an approximation; reported)
//   (0018,1164) Imager Pixel Spacing         -> pixel_spacing_mm (DICOM lists the row spacing
//               first: pixel_spacing_mm = {value 2, value 1})
//   (0028,0010) Rows, (0028,0011) Columns    -> height, width
// The tags are looked up at the top level first and then inside sequences (enhanced XA keeps
// them in functional groups). Tags a file lacks take the given defaults, and the result lists
// each one, so a node can warn about it.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "nodes/registration/carm.hpp"

namespace cathflow::registration {

struct XaGeometryRead {
  CArmGeometry geometry;
  std::vector<std::string> from_file;  // "Positioner Primary Angle (0018,1510) = -32"
  std::vector<std::string> defaulted;  // "Distance Source to Detector (0018,1110) absent: 1200 mm"
  std::string modality;
};

/// Reads the geometry tags of `file`. Throws std::runtime_error naming the file (and tag) when
/// the file cannot be read as DICOM, is not an X-ray image (Modality XA or RF), or a tag holds a
/// value that is not a number or is out of range.
XaGeometryRead read_xa_geometry(const std::filesystem::path& file, const CArmGeometry& defaults);

}  // namespace cathflow::registration
