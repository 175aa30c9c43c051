// nodes/io/nifti_volume.hpp — NIfTI-1 volumes through nifticlib (Debian libnifti2-dev): 3-D and
// 4-D images (4-D = one Volume per time point, e.g. the phases of a cine), any scalar datatype,
// scl_slope / scl_inter applied, the sform (preferred) or qform mapped from NIfTI's RAS+ to DICOM
// LPS (x and y negated), spatial units converted to mm and the time step to ms.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/types/volume.hpp"

namespace cathflow::io {

struct NiftiInfo {
  std::string transform;  // "sform (code N)", "qform (code N)" or "pixdim only (no qform/sform)"
  double time_step_ms = 0;
  int time_points = 1;
};

/// Reads a .nii / .nii.gz / .hdr+.img file. Throws std::runtime_error naming the file and the
/// field on any problem (missing, unreadable, unsupported datatype, more than 4 dimensions...).
std::vector<Volume> read_nifti(const std::filesystem::path& file, NiftiInfo* info = nullptr);

/// Writes volumes of equal geometry as one 3-D (one volume) or 4-D NIfTI-1 file (float32, sform
/// and qform from index_to_patient, converted to RAS), atomically (temporary file + rename).
void write_nifti(const std::filesystem::path& file, const std::vector<Volume>& volumes,
                 double time_step_ms = 0);

}  // namespace cathflow::io
