// cathflow/core/types/volume.hpp — image volumes (port types `Volume` and `LabelVolume`).
//
// Voxels are stored x fastest, then y, then z (column i, row j, slice k). `index_to_patient`
// maps (i, j, k, 1) to DICOM patient coordinates (LPS, mm): its columns are the row direction
// times column spacing, the column direction times row spacing, the slice step, and the
// position of voxel (0,0,0).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/math/linalg.hpp"

namespace cathflow {

struct VolumeGeometry {
  std::array<int, 3> size{0, 0, 0};          // nx (columns), ny (rows), nz (slices)
  std::array<double, 3> spacing{1, 1, 1};    // mm between voxel centres along i, j, k
  Mat4 index_to_patient = Mat4::identity();  // (i,j,k) -> LPS mm

  std::size_t voxel_count() const { return static_cast<std::size_t>(size[0]) * size[1] * size[2]; }
  std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * size[1] + j) * size[0] + i;
  }
  Vec3 to_patient(const Vec3& ijk) const { return index_to_patient.transform_point(ijk); }
};

/// Where a volume sits in the cardiac cycle, and the series facts later stages need.
struct CineInfo {
  int phase_index = 0;  // 0-based
  int phase_count = 1;
  double trigger_time_ms = 0;        // delay after the R-wave (0018,1060)
  double nominal_interval_ms = 0;    // RR interval of the acquisition (0018,1062), 0 = unknown
  int cardiac_number_of_images = 0;  // (0018,1090)
  double heart_rate_bpm = 0;         // (0018,1088)
  std::string patient_position;      // HFS, FFS, ...
  std::string series_uid;
  std::string series_description;
  std::string modality;
  std::string manufacturer;
  // Who and what, exactly as the DICOM has them (empty when not from DICOM): for report headers.
  std::string patient_name;       // (0010,0010)
  std::string patient_id;         // (0010,0020)
  std::string study_date;         // (0008,0020), YYYYMMDD
  std::string study_description;  // (0008,1030)
};

struct Volume {
  VolumeGeometry geom;
  std::vector<float> voxels;  // rescaled values (RescaleSlope/Intercept applied)
  CineInfo cine;

  float at(int i, int j, int k) const { return voxels[geom.index(i, j, k)]; }
};

struct LabelVolume {
  VolumeGeometry geom;
  std::vector<std::uint8_t> labels;  // 0 = background, >0 = label
  CineInfo cine;
  /// When the labels come from thresholding an image: the level (image units) they were cut at,
  /// so surface nodes given that image can place vertices between voxels. NaN: not known.
  double source_level = std::numeric_limits<double>::quiet_NaN();

  std::uint8_t at(int i, int j, int k) const { return labels[geom.index(i, j, k)]; }
};

}  // namespace cathflow
