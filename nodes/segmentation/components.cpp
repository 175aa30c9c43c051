// nodes/segmentation/components.cpp — segmentation.Components: keeps one 3-D connected
// component of each phase's segmentation — the largest, or the one containing a seed point
// given in patient coordinates — and reports the component count and sizes as diagnostics.
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/graph/node.hpp"
#include "core/types/volume.hpp"
#include "nodes/segmentation/binary_ops.hpp"

namespace cathflow {
namespace {

class Components final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("segmentation.Components",
                    "Keeps one 3-D connected component of each phase's segmentation: the "
                    "largest, or the one containing a seed point (patient LPS mm). Reports the "
                    "number of components and the largest sizes (voxels and ml) as node info. "
                    "6-connectivity matches meshing.MarchingCubes' separation of diagonal "
                    "voxels, so one component gives one closed surface.")
        .input("labels", "LabelVolume", "binary segmentation of one phase (non-zero = foreground)")
        .output("labels", "LabelVolume", "the kept component as `label`, all else background")
        .param(ParamDecl::choice("select", "largest", {"largest", "seed"},
                                 "largest: the component with most voxels; seed: the one holding "
                                 "the voxel nearest to `seed`"))
        .param(ParamDecl::vec3("seed", Vec3{0, 0, 0},
                               "seed point in patient coordinates (LPS), used when select = seed")
                   .with_unit("mm"))
        .param(ParamDecl::choice("connectivity", "6", {"6", "26"},
                                 "voxel neighbourhood: 6 (faces) or 26 (faces, edges, corners)"))
        .param(ParamDecl::integer("label", 1, "label value of the kept component").range(1, 255))
        .parallel();
  }

  void configure(const Params& p) override {
    seed_mode_ = p.get_enum("select") == "seed";
    seed_ = p.get_vec3("seed");
    conn_ = p.get_enum("connectivity") == "26" ? segmentation::Connectivity::TwentySix
                                               : segmentation::Connectivity::Six;
    label_ = static_cast<std::uint8_t>(p.get_int("label"));
  }

  void process(Context& ctx) override {
    const auto in = ctx.in<LabelVolume>("labels");
    const std::string phase = "phase " + std::to_string(in->cine.phase_index) + " of " +
                              std::to_string(in->cine.phase_count);
    const auto cc = segmentation::connected_components(*in, conn_);
    if (cc.sizes.empty())
      throw std::runtime_error(phase +
                               ": the segmentation has no foreground voxel, so there is "
                               "no component to keep (check the threshold upstream)");
    const double ml = segmentation::voxel_volume_ml(in->geom);
    std::int32_t which = 1;
    if (seed_mode_) {
      std::array<int, 3> ijk{};
      char where[160];
      std::snprintf(where, sizeof where, "seed (%.1f, %.1f, %.1f) mm", seed_.x, seed_.y, seed_.z);
      if (!segmentation::patient_to_voxel(in->geom, seed_, ijk))
        throw std::runtime_error(phase + ": " + where + " lies outside the volume: " +
                                 segmentation::volume_bounds_text(in->geom) +
                                 " (run `cathflow dicom-info` for the series' bounds)");
      which = cc.id[in->geom.index(ijk[0], ijk[1], ijk[2])];
      if (which == 0)
        throw std::runtime_error(phase + ": " + where + " falls on background voxel (" +
                                 std::to_string(ijk[0]) + ", " + std::to_string(ijk[1]) + ", " +
                                 std::to_string(ijk[2]) + "); expected a foreground voxel (" +
                                 segmentation::volume_bounds_text(in->geom) + ")");
    }
    std::string sizes;
    for (std::size_t n = 0; n < cc.sizes.size() && n < 5; ++n) {
      char b[80];
      std::snprintf(b, sizeof b, "%s%zu (%.2f ml)", n ? ", " : "", cc.sizes[n], cc.sizes[n] * ml);
      sizes += b;
    }
    if (cc.sizes.size() > 5) sizes += ", ...";
    ctx.info(phase + ": " + std::to_string(cc.sizes.size()) + " components, sizes " + sizes +
             "; kept #" + std::to_string(which) + " (" + std::to_string(cc.sizes[which - 1]) +
             " voxels)");
    auto out = std::make_shared<LabelVolume>(segmentation::keep_component(*in, cc, which, label_));
    if (cc.sizes[which - 1] == out->labels.size())
      throw std::runtime_error(phase + ": every voxel is foreground; a surface needs background");
    ctx.emit<LabelVolume>("labels", std::move(out));
  }

 private:
  bool seed_mode_ = false;
  Vec3 seed_{};
  segmentation::Connectivity conn_ = segmentation::Connectivity::Six;
  std::uint8_t label_ = 1;
};
CATHFLOW_REGISTER_NODE(Components);

}  // namespace
}  // namespace cathflow
