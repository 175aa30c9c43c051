// nodes/meshing/marching_cubes.hpp — Lorensen & Cline marching cubes on a scalar field sampled
// on a volume's voxel grid, and the label-indicator field (optionally Gaussian-smoothed in mm)
// that meshing.MarchingCubes and meshing.DelaunaySurface both mesh.
//
// The case table is generated, not typed in: for each of the 256 corner configurations the
// iso-lines on the six cube faces are built with one fixed rule for ambiguous faces (diagonal
// inside corners are kept apart, i.e. the inside is 6-connected), oriented so that the inside is
// on their right seen from outside the cube, and chained into loops that are fanned into
// triangles. Because a face's lines depend only on that face's four corners, neighbouring cubes
// agree on every shared face: with vertices welded on shared edges the output has no cracks, and
// for a field whose inside does not touch the border (the grid is padded with "outside" samples)
// the surface is closed, 2-manifold and oriented with normals pointing out of the inside region.
#pragma once

#include <cstdint>
#include <vector>

#include "core/types/mesh.hpp"
#include "core/types/volume.hpp"

namespace cathflow::meshing {

/// Iso-surface {f = iso} of a field of geom.voxel_count() samples (x fastest), inside = f > iso.
/// Vertices are in patient mm (geom.index_to_patient), triangles counter-clockwise seen from
/// outside (the mapping's handedness is taken into account). Samples beyond the grid count as
/// outside, and a vertex between a border sample and that padding sits half a voxel out.
Mesh marching_cubes(const float* field, const VolumeGeometry& geom, float iso);

/// The case table: for configuration c (bit n set when corner n = (n&1, n>>1&1, n>>2&1) is
/// inside), triangles as triples of cube edge ids. Exposed for tests.
const std::vector<std::array<std::uint8_t, 3>>& mc_case_triangles(int config);
/// Cube edge e joins corners mc_edge_corners(e)[0] and [1].
std::array<int, 2> mc_edge_corners(int edge);

/// 1 where the label matches (label == 0: any non-zero label), 0 elsewhere; if sigma_mm > 0
/// the indicator is then blurred with a Gaussian of that standard deviation in mm (sigma /
/// spacing voxels along each axis, truncated at 3 sigma; zero padding), so anisotropic slices
/// blend smoothly. Thresholding the result at 0.5 gives the surface.
std::vector<float> label_indicator(const LabelVolume& l, int label, double sigma_mm);

/// The scalar field a surface node meshes, and the grid it lives on.
struct SurfaceField {
  std::vector<float> values;  // geom.voxel_count() samples, x fastest
  VolumeGeometry geom;        // the label volume's, or finer along k when upsampled
  float iso = 0.5f;           // inside = value > iso
};
struct FieldOptions {
  int label = 0;        // which label is inside (0: any non-zero label)
  double sigma_mm = 0;  // Gaussian smoothing of the field (0: none)
  /// Mask mode only: slices farther apart than this (mm) are first linearly interpolated to at
  /// most this spacing, so that the smoothing also acts across thick slices (0: never).
  double max_slice_spacing_mm = 0;
  /// Mask mode only: choose the iso value so that the region above it holds as many (fine
  /// grid) voxels as the label does, instead of 0.5. Gaussian smoothing otherwise shrinks convex
  /// shapes by about sigma^2 times the mean curvature. Acts only when the field is smoothed.
  bool preserve_volume = true;
};
/// Mask mode (image == nullptr): the label's indicator, optionally interpolated across thick
/// slices and smoothed, with its iso value.
/// Image mode: the image the labels were thresholded from, optionally smoothed, then clamped so
/// that label voxels lie strictly above `level` and all others strictly below. The iso-surface
/// at `level` then has exactly the label's topology (the same cubes are cut as for the binary
/// mask) while vertices sit where the grey values cross the level — sub-voxel accuracy from
/// partial volume, which a binary mask loses (with 8 mm slices that is up to 4 mm at a base cap).
/// Throws std::invalid_argument when the label has no voxel or the image does not match.
SurfaceField make_surface_field(const LabelVolume& l, const FieldOptions& o,
                                const Volume* image = nullptr, double level = 0);

/// Determinant of the 3x3 linear part of index_to_patient (negative: the mapping mirrors, so
/// triangle winding must be flipped to keep outward normals).
double linear_determinant(const Mat4& m);

}  // namespace cathflow::meshing
