// nodes/segmentation/morphology.cpp — segmentation.Morphology: binary opening or closing with
// an ellipsoidal structuring element whose radius is given in millimetres, so 1.5 x 1.5 x 8 mm
// voxels get an element that is wide in-plane and (for radii < 8 mm) flat across slices.
#include <memory>
#include <stdexcept>
#include <string>

#include "core/graph/node.hpp"
#include "core/types/volume.hpp"
#include "nodes/segmentation/binary_ops.hpp"

namespace cathflow {
namespace {

class Morphology final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("segmentation.Morphology",
                    "Binary opening (erode then dilate: removes specks and thin bridges) or "
                    "closing (dilate then erode: fills small holes and gaps) of each phase's "
                    "segmentation with an ellipsoid of the given radius in mm. Voxels outside "
                    "the volume count as background. Foreground becomes `label`.")
        .input("labels", "LabelVolume", "binary segmentation of one phase (non-zero = foreground)")
        .output("labels", "LabelVolume", "the opened or closed segmentation, same geometry")
        .param(ParamDecl::choice("operation", "open", {"open", "close"},
                                 "open: erode then dilate; close: dilate then erode"))
        .param(ParamDecl::real("radius", 2.0,
                               "radius of the ellipsoidal structuring element; along each axis "
                               "it spans floor(radius / spacing) voxels either side")
                   .range(0, 50)
                   .with_unit("mm"))
        .param(ParamDecl::integer("label", 1, "label value of foreground voxels in the output")
                   .range(1, 255))
        .parallel();
  }

  void configure(const Params& p) override {
    op_ = p.get_enum("operation");
    radius_ = p.get_float("radius");
    label_ = static_cast<std::uint8_t>(p.get_int("label"));
  }

  void process(Context& ctx) override {
    const auto in = ctx.in<LabelVolume>("labels");
    const std::string phase = "phase " + std::to_string(in->cine.phase_index) + " of " +
                              std::to_string(in->cine.phase_count);
    auto out =
        std::make_shared<LabelVolume>(op_ == "open" ? segmentation::open(*in, radius_, label_)
                                                    : segmentation::close(*in, radius_, label_));
    const std::size_t fg = segmentation::count_foreground(*out);
    const auto r = segmentation::element_radius_voxels(in->geom, radius_);
    const std::string what = op_ + " with radius " + std::to_string(radius_) + " mm (" +
                             std::to_string(r[0]) + "x" + std::to_string(r[1]) + "x" +
                             std::to_string(r[2]) + " voxels half-extent)";
    if (fg == 0)
      throw std::runtime_error(phase + ": " + what + " removes every foreground voxel (" +
                               std::to_string(segmentation::count_foreground(*in)) +
                               " before); use a smaller radius");
    if (fg == out->labels.size())
      throw std::runtime_error(phase + ": " + what + " makes every voxel foreground");
    ctx.info(phase + ": " + what + ": " + std::to_string(segmentation::count_foreground(*in)) +
             " -> " + std::to_string(fg) + " foreground voxels");
    ctx.emit<LabelVolume>("labels", std::move(out));
  }

 private:
  std::string op_ = "open";
  double radius_ = 2.0;
  std::uint8_t label_ = 1;
};
CATHFLOW_REGISTER_NODE(Morphology);

}  // namespace
}  // namespace cathflow
