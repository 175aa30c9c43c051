// nodes/registration/frames.hpp — the frames of the MRI-to-X-ray chain and the transforms between
// them that follow from DICOM alone: voxel index -> patient (DICOM geometry) and patient ->
// scanner/table axes (Patient Position, (0018,5100)).
//
// Frame names used across cathflow (see DESIGN.md):
//   mri_image   voxel indices (i, j, k) of an MRI volume
//   patient     DICOM patient coordinates (LPS, mm): +x patient's left, +y posterior, +z head
//   mr_table    MR table top: +x the table's left and +z its head end as seen by a patient lying
//               head first supine (HFS), +y down into the table; for HFS these are the patient's
//               axes
//   xray_table  X-ray table top, same axes convention
//   carm        C-arm isocentre, axes of the X-ray table (see carm.hpp)
// A Projection maps one of them to detector pixels.
//
// Patient Position gives the rotation patient -> table axes (the scanner reports patient
// coordinates for the position the operator entered; the table does not know which way the
// patient lies). Columns of the rotation are the images of the patient's +x (left), +y
// (posterior), +z (head):
//   HFS  L->+x  P->+y  H->+z   (identity)         FFS  L->-x  P->+y  H->-z
//   HFP  L->-x  P->-y  H->+z                      FFP  L->+x  P->-y  H->-z
//   HFDL L->+y  P->-x  H->+z  (left side down)    FFDL L->+y  P->+x  H->-z
//   HFDR L->-y  P->+x  H->+z  (right side down)   FFDR L->-y  P->-x  H->-z
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/math/linalg.hpp"
#include "core/types/geometry.hpp"
#include "core/types/volume.hpp"

namespace cathflow::registration {

inline constexpr const char* kFrameMriImage = "mri_image";
inline constexpr const char* kFramePatient = "patient";
inline constexpr const char* kFrameMrTable = "mr_table";
inline constexpr const char* kFrameXrayTable = "xray_table";
inline constexpr const char* kFrameCarm = "carm";

enum class PatientPosition { HFS, FFS, HFP, FFP, HFDL, HFDR, FFDL, FFDR };

/// The DICOM defined terms, in the order of the enum.
const std::vector<std::string>& patient_position_names();
std::string_view to_string(PatientPosition p);
/// Parses a defined term (case-insensitive, surrounding blanks ignored); nullopt when unknown.
std::optional<PatientPosition> patient_position_from_string(std::string_view s);

/// The proper rotation patient (LPS) -> table axes for a patient position (table above).
Mat4 patient_to_table_rotation(PatientPosition p);

/// voxel index -> patient transform of a volume ("mri_image" -> "patient"). Throws
/// std::invalid_argument (naming what is wrong) when the geometry is singular or not finite.
Transform index_to_patient_transform(const VolumeGeometry& g);

/// patient -> mr_table: rotation by patient position, then `table_offset_mm` (in table axes:
/// where the DICOM patient origin lies on the table top).
Transform patient_to_table_transform(PatientPosition p, const Vec3& table_offset_mm,
                                     const std::string& to = kFrameMrTable);

}  // namespace cathflow::registration
