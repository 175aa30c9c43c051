// Registers cathflow's port types (stable names, DESIGN.md) and implements the small geometric
// helpers of the payload types.
#include <stdexcept>
#include <string>

#include "core/graph/port_types.hpp"
#include "core/types/contour.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/signals.hpp"
#include "core/types/volume.hpp"

namespace cathflow {

CATHFLOW_REGISTER_PORT_TYPE(void, "Any", "any payload; checked when the message arrives", 0xB0B0B0);
CATHFLOW_REGISTER_PORT_TYPE(std::int64_t, "Int", "a 64-bit integer", 0x4FA3E0);
CATHFLOW_REGISTER_PORT_TYPE(double, "Float", "a double-precision number", 0x7EC8A0);
CATHFLOW_REGISTER_PORT_TYPE(std::string, "String", "a text string", 0xE0C04F);
CATHFLOW_REGISTER_PORT_TYPE(Volume, "Volume", "a 3-D image of one cardiac phase, LPS mm geometry",
                            0xD9534F);
CATHFLOW_REGISTER_PORT_TYPE(LabelVolume, "LabelVolume", "a segmentation with volume geometry",
                            0xF0AD4E);
CATHFLOW_REGISTER_PORT_TYPE(ContourStack, "ContourStack", "contours per slice for one phase",
                            0x9B59B6);
CATHFLOW_REGISTER_PORT_TYPE(Mesh, "Mesh", "a triangle surface mesh in mm", 0x5CB85C);
CATHFLOW_REGISTER_PORT_TYPE(MeshSeries, "MeshSeries", "one mesh per cardiac phase", 0x2E8B57);
CATHFLOW_REGISTER_PORT_TYPE(Transform, "Transform", "a 4x4 transform between named frames",
                            0x5BC0DE);
CATHFLOW_REGISTER_PORT_TYPE(Projection, "Projection", "a 3x4 projection to detector pixels",
                            0x337AB7);
CATHFLOW_REGISTER_PORT_TYPE(Pose, "Pose", "a tracked pose with validity and time", 0x46B8DA);
CATHFLOW_REGISTER_PORT_TYPE(XrayFrame, "XrayFrame", "a grey-scale fluoroscopy frame", 0xCCCCCC);
CATHFLOW_REGISTER_PORT_TYPE(Image2D, "Image2D", "an 8-bit colour or grey image", 0xE67E22);
CATHFLOW_REGISTER_PORT_TYPE(EcgSamples, "EcgSamples", "a block of ECG samples", 0xE74C3C);
CATHFLOW_REGISTER_PORT_TYPE(RPeak, "RPeak", "a detected R-wave", 0xC0392B);
CATHFLOW_REGISTER_PORT_TYPE(CardiacPhase, "CardiacPhase", "the cardiac phase at a frame's time",
                            0xFF6F91);

double enclosed_volume_mm3(const Mesh& m) {
  double v6 = 0;
  for (const auto& t : m.triangles) {
    const Vec3& a = m.vertices[t[0]];
    const Vec3& b = m.vertices[t[1]];
    const Vec3& c = m.vertices[t[2]];
    v6 += dot(a, cross(b, c));
  }
  return v6 / 6.0;
}

double surface_area_mm2(const Mesh& m) {
  double a2 = 0;
  for (const auto& t : m.triangles) {
    const Vec3& a = m.vertices[t[0]];
    a2 += norm(cross(m.vertices[t[1]] - a, m.vertices[t[2]] - a));
  }
  return a2 / 2.0;
}

Transform Transform::inverse() const {
  return Transform{cathflow::inverse(matrix), to, from};
}

Transform compose(const Transform& first, const Transform& second) {
  if (first.to != second.from)
    throw std::invalid_argument("cannot compose transforms: the first maps '" + first.from +
                                "' -> '" + first.to + "' but the second starts from '" +
                                second.from + "' (expected '" + first.to + "')");
  return Transform{second.matrix * first.matrix, first.from, second.to};
}

std::array<double, 2> Projection::project(const Vec3& p, double* depth) const {
  const double u = P[0] * p.x + P[1] * p.y + P[2] * p.z + P[3];
  const double v = P[4] * p.x + P[5] * p.y + P[6] * p.z + P[7];
  const double w = P[8] * p.x + P[9] * p.y + P[10] * p.z + P[11];
  if (depth) *depth = w;
  return {u / w, v / w};
}

Projection compose(const Transform& t, const Projection& p) {
  if (t.to != p.from)
    throw std::invalid_argument("cannot apply projection: the transform maps '" + t.from +
                                "' -> '" + t.to + "' but the projection starts from '" + p.from +
                                "' (expected '" + t.to + "')");
  Projection r = p;
  for (int row = 0; row < 3; ++row)
    for (int c = 0; c < 4; ++c) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += p.P[row * 4 + k] * t.matrix(k, c);
      r.P[row * 4 + c] = s;
    }
  r.from = t.from;
  return r;
}

}  // namespace cathflow
