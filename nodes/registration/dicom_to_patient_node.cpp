// registration.DicomToPatient — the voxel index -> patient (LPS mm) transform of an MRI volume,
// from its DICOM geometry (Image Position / Orientation, Pixel Spacing, slice positions).
#include <memory>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "core/types/volume.hpp"
#include "nodes/registration/frames.hpp"

namespace cathflow::registration {
namespace {

class DicomToPatient final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "registration.DicomToPatient",
               "The first link of the registration chain: maps voxel indices (i column, j row, "
               "k slice) of an MRI volume to DICOM patient coordinates (LPS, mm: +x patient's "
               "left, +y posterior, +z head), from the volume's geometry as read from its "
               "DICOM header (Image Position (Patient) (0020,0032), Image Orientation "
               "(Patient) (0020,0037), Pixel Spacing (0028,0030) and the slice positions). "
               "Emits one transform per volume (one per cardiac phase), frames 'mri_image' -> "
               "'patient'. Fails when the geometry is singular or not finite.")
        .input("volume", "Volume", "an MRI volume with its DICOM geometry")
        .output("transform", "Transform",
                "voxel index -> patient (LPS mm), frames 'mri_image' -> 'patient'");
  }

  void process(Context& ctx) override {
    const auto vol = ctx.in<Volume>("volume");
    try {
      ctx.emit("transform",
               std::make_shared<const Transform>(index_to_patient_transform(vol->geom)));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("node '" + ctx.node_id() + "': input volume (phase " +
                                  std::to_string(vol->cine.phase_index) + "): " + e.what());
    }
  }
};
CATHFLOW_REGISTER_NODE(DicomToPatient);

}  // namespace
}  // namespace cathflow::registration
