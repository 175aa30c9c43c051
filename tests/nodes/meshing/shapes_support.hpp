// tests/nodes/meshing/shapes_support.hpp — analytic test volumes for the meshing and
// segmentation tests: an axis-aligned ellipsoid rasterised with 4x4x4 supersampling (a voxel is
// foreground when most of its sub-samples are inside; the grey image holds the inside fraction),
// on a grid of chosen spacing and, optionally, an oblique or mirrored index->patient mapping.
#pragma once

#include <cmath>

#include "core/phantom/phantom_model.hpp"
#include "core/types/volume.hpp"

namespace cathflow::test {

struct EllipsoidCase {
  Vec3 centre{50.3, 49.1, 50.7};  // in the grid's mm frame (index * spacing)
  Vec3 semi_axes{30, 24, 36};
  std::array<int, 3> size{100, 100, 100};
  std::array<double, 3> spacing{1, 1, 1};
  Mat4 rotation = Mat4::identity();  // applied after scaling, before `offset`
  Vec3 offset{0, 0, 0};

  VolumeGeometry geometry() const {
    VolumeGeometry g;
    g.size = size;
    g.spacing = spacing;
    Mat4 s = Mat4::identity();
    for (int a = 0; a < 3; ++a) s(a, a) = spacing[a];
    g.index_to_patient = Mat4::translation(offset) * rotation * s;
    return g;
  }
  double volume_mm3() const {
    return 4.0 / 3.0 * 3.14159265358979323846 * semi_axes.x * semi_axes.y * semi_axes.z;
  }
  /// Exact unsigned distance of a patient point to the ellipsoid surface.
  double distance(const Vec3& patient) const {
    const Vec3 grid = inverse(Mat4::translation(offset) * rotation).transform_point(patient);
    Vec3 cp;
    return phantom::closest_point_on_ellipsoid(semi_axes, grid - centre, cp);
  }
  /// Inside fraction of each voxel (4x4x4 sub-samples), as a grey image scaled to `bright`.
  Volume image(float bright = 1000.f, float dark = 100.f) const {
    Volume v;
    v.geom = geometry();
    v.voxels.resize(v.geom.voxel_count());
    for (int k = 0; k < size[2]; ++k)
      for (int j = 0; j < size[1]; ++j)
        for (int i = 0; i < size[0]; ++i) {
          int in = 0;
          for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b)
              for (int c = 0; c < 4; ++c) {
                const double x = (i + (a + .5) / 4 - .5) * spacing[0] - centre.x;
                const double y = (j + (b + .5) / 4 - .5) * spacing[1] - centre.y;
                const double z = (k + (c + .5) / 4 - .5) * spacing[2] - centre.z;
                const Vec3& e = semi_axes;
                if (x * x / (e.x * e.x) + y * y / (e.y * e.y) + z * z / (e.z * e.z) < 1) ++in;
              }
          v.voxels[v.geom.index(i, j, k)] = dark + (bright - dark) * in / 64.f;
        }
    return v;
  }
  /// Foreground where the inside fraction exceeds one half (label 1).
  LabelVolume labels() const {
    const Volume v = image(1.f, 0.f);
    LabelVolume l;
    l.geom = v.geom;
    l.labels.resize(v.voxels.size());
    for (std::size_t n = 0; n < v.voxels.size(); ++n) l.labels[n] = v.voxels[n] > 0.5f;
    l.source_level = 0.5;
    return l;
  }
};

}  // namespace cathflow::test
