// render.SliceView — one slice of a volume with window/level, label outlines and contours,
// rendered offscreen to Image2D. Drawing is in slice_view.hpp (shared with the editor).
#include <memory>

#include "core/graph/node.hpp"
#include "core/types/contour.hpp"
#include "core/types/image.hpp"
#include "core/types/volume.hpp"
#include "nodes/render/gl.hpp"
#include "nodes/render/slice_view.hpp"

namespace cathflow::render {
namespace {

class SliceView final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("render.SliceView",
                    "Renders one slice of a volume offscreen (EGL) with window/level, the "
                    "outlines of a label volume (one colour per label) and the contours lying "
                    "in that slice (flagged contours in orange). Axis k shows slice k as "
                    "acquired (i right, j down); axes i and j show the other two directions "
                    "with k up. Output pixels are square in mm. Fires whenever an input changes.")
        .optional_input("volume", "Volume", "the image volume (newest held)")
        .optional_input("labels", "LabelVolume",
                        "labels to outline (newest held; same grid as the volume)")
        .optional_input("contours", "ContourStack", "contours to draw (newest held, patient mm)")
        .output("image", "Image2D", "the slice view, RGB 8 bit")
        .param(ParamDecl::choice("axis", "k", {"i", "j", "k"},
                                 "index axis across which the slice is cut (k = the acquired "
                                 "slices)"))
        .param(ParamDecl::integer("slice", -1, "index along the axis, -1 = the middle")
                   .range(-1, 65535))
        .param(ParamDecl::real("window", 0,
                               "window width in image units, 0 = the slice's "
                               "min..max")
                   .range(0, 1e9))
        .param(ParamDecl::real("level", 0, "window centre in image units (window > 0)"))
        .param(ParamDecl::real("pixel_mm", 0,
                               "output pixel size, 0 = the finest spacing of the "
                               "slice")
                   .range(0, 100)
                   .with_unit("mm"))
        .param(ParamDecl::integer("outline_px", 1, "label outline thickness")
                   .range(1, 8)
                   .with_unit("px"))
        .param(ParamDecl::string("contour_color", "#33e6ff", "contour colour"))
        .param(ParamDecl::boolean("caption", true, "write the slice (and phase) top left"));
  }
  void configure(const Params& p) override {
    const std::string a = p.get_enum("axis");
    style_.axis = a[0];
    style_.slice = static_cast<int>(p.get_int("slice"));
    style_.window = p.get_float("window");
    style_.level = p.get_float("level");
    style_.pixel_mm = p.get_float("pixel_mm");
    style_.outline_px = static_cast<int>(p.get_int("outline_px"));
    style_.contour_color = parse_color(p.get_string("contour_color"), "param 'contour_color'");
    style_.caption = p.get_bool("caption");
  }
  ~SliceView() override { release(); }

  void process(Context& ctx) override {
    const auto vol = ctx.has_input("volume") ? ctx.in<Volume>("volume") : nullptr;
    const auto lab = ctx.has_input("labels") ? ctx.in<LabelVolume>("labels") : nullptr;
    const auto cs = ctx.has_input("contours") ? ctx.in<ContourStack>("contours") : nullptr;
    if (!vol && !lab) return;  // nothing to cut a slice from yet
    Image2D img;
    try {
      run_on_gl_thread([&] {
        if (!gl_) gl_ = std::make_unique<OffscreenContext>();
        OffscreenContext::Current current(*gl_);
        if (!r_) r_ = std::make_unique<SliceViewRenderer>();
        img = r_->render(vol.get(), lab.get(), cs.get(), style_);
      });
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("inputs 'volume'/'labels': ") + e.what());
    }
    ctx.emit("image", std::make_shared<const Image2D>(std::move(img)));
  }
  void finish(Context&) override { release(); }

 private:
  void release() {
    if (!gl_) return;
    run_on_gl_thread([&] {
      if (r_) {
        OffscreenContext::Current current(*gl_);
        r_.reset();
      }
      gl_.reset();
    });
  }
  SliceViewStyle style_;
  std::unique_ptr<OffscreenContext> gl_;
  std::unique_ptr<SliceViewRenderer> r_;
};
CATHFLOW_REGISTER_NODE(SliceView);

}  // namespace
}  // namespace cathflow::render
