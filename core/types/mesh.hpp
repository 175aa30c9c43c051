// cathflow/core/types/mesh.hpp — triangle meshes (port types `Mesh` and `MeshSeries`).
//
// A Mesh is plain data: vertices in millimetres in the frame named by `frame` (default
// "patient", DICOM LPS), triangles as vertex index triples, counter-clockwise seen from outside
// for closed meshes (outward normals). Only nodes/render uploads meshes to OpenGL.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/math/linalg.hpp"

namespace cathflow {

struct Mesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  std::string frame = "patient";
  int phase_index = 0;
  int phase_count = 1;
  double trigger_time_ms = 0;
  double nominal_interval_ms = 0;  // RR interval of the acquisition, 0 = unknown
};

/// One mesh per cardiac phase, ordered by phase, with the acquisition's timing.
struct MeshSeries {
  std::vector<std::shared_ptr<const Mesh>> phases;
  std::vector<double> trigger_times_ms;  // one per phase, ascending
  double nominal_interval_ms = 0;        // RR interval of the acquisition, 0 = unknown
};

/// Signed volume enclosed by a closed, consistently oriented mesh, in mm^3 (divergence theorem).
double enclosed_volume_mm3(const Mesh& m);
/// Total surface area in mm^2.
double surface_area_mm2(const Mesh& m);

}  // namespace cathflow
