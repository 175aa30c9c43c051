// nodes/segmentation/binary_ops.hpp — the algorithms behind segmentation.Threshold,
// segmentation.Morphology and segmentation.Components, as plain functions on core's Volume and
// LabelVolume so that tests and benchmarks can call them without a graph.
//
// Conventions: a LabelVolume voxel is foreground when its label is non-zero. Voxels outside the
// volume count as background (morphology and component boundaries do not wrap or clamp).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/types/volume.hpp"

namespace cathflow::segmentation {

/// Smallest and largest voxel value (NaNs ignored). Throws std::invalid_argument on an empty
/// volume.
std::pair<float, float> intensity_range(const Volume& v);

/// Otsu's threshold (maximum between-class variance) on a `bins`-bin histogram of the voxel
/// values, returned in image units (the upper edge of the background class).
double otsu_level(const Volume& v, int bins = 1024);

/// label where value > level (strictly above), 0 elsewhere; same geometry and cine info.
LabelVolume threshold_above(const Volume& v, double level, std::uint8_t label = 1);

/// Number of foreground voxels.
std::size_t count_foreground(const LabelVolume& l);

/// Binary erosion / dilation with an ellipsoidal structuring element of the given radius in mm
/// (radius / spacing voxels along each axis, so anisotropic spacing is respected). Foreground
/// voxels keep the label value `label`; the output is binary (0 / label).
LabelVolume erode(const LabelVolume& in, double radius_mm, std::uint8_t label = 1);
LabelVolume dilate(const LabelVolume& in, double radius_mm, std::uint8_t label = 1);
/// Opening (erode then dilate) removes specks and thin bridges; closing (dilate then erode)
/// fills small holes and gaps.
LabelVolume open(const LabelVolume& in, double radius_mm, std::uint8_t label = 1);
LabelVolume close(const LabelVolume& in, double radius_mm, std::uint8_t label = 1);

/// The structuring element's half extents in voxels along i, j, k (floor(radius / spacing)).
std::array<int, 3> element_radius_voxels(const VolumeGeometry& g, double radius_mm);

enum class Connectivity { Six = 6, TwentySix = 26 };

struct ComponentLabels {
  std::vector<std::int32_t> id;    // per voxel: 0 background, 1..n component (largest first)
  std::vector<std::size_t> sizes;  // voxels per component, index 0 = component 1, descending
};

/// 3-D connected components of the foreground; components numbered by decreasing size (ties by
/// first voxel in storage order, so the numbering is deterministic).
ComponentLabels connected_components(const LabelVolume& l, Connectivity c);

/// A volume with only component `which` (1-based as in ComponentLabels) kept, as label `label`.
LabelVolume keep_component(const LabelVolume& l, const ComponentLabels& cc, std::int32_t which,
                           std::uint8_t label);

/// The voxel (i, j, k) nearest to a patient-space point, or false when it lies outside.
bool patient_to_voxel(const VolumeGeometry& g, const Vec3& p, std::array<int, 3>& ijk);

/// Volume of one voxel in ml.
double voxel_volume_ml(const VolumeGeometry& g);

/// Where a volume lies, for messages about seeds and ROIs: "the volume spans x a..b, y c..d,
/// z e..f mm (patient LPS, voxel centres; centre (x, y, z) mm; N x M x K voxels)".
std::string volume_bounds_text(const VolumeGeometry& g);

}  // namespace cathflow::segmentation
