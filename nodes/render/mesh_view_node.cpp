// render.MeshView — renders a mesh or a mesh series offscreen to Image2D with an orbit camera:
// one chosen phase, every phase in turn (play), or a montage of all phases in one image.
// Drawing is in mesh_view.hpp (shared with the editor's 3-D viewer).
#include <memory>

#include "core/graph/node.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "nodes/render/gl.hpp"
#include "nodes/render/mesh_view.hpp"

namespace cathflow::render {
namespace {

class MeshView final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("render.MeshView",
                    "Renders a mesh or a mesh series offscreen (EGL) with an orbit camera about "
                    "the series' bounding-box centre: azimuth about the patient's head-foot "
                    "axis (0 = anterior view, +90 = from the patient's left), elevation toward "
                    "the head. Fires on each new mesh or series; play = 'all' emits one image "
                    "per phase (a set, index = phase), 'montage' one image of all phases.")
        .optional_input("series", "MeshSeries", "a mesh series (one mesh per phase)")
        .optional_input("mesh", "Mesh", "a single mesh (shown when no series is connected)")
        .output("image", "Image2D", "the rendered view(s), RGB 8 bit")
        .param(ParamDecl::integer("width", 512, "image width (montage: per tile)")
                   .range(16, 8192)
                   .with_unit("px"))
        .param(ParamDecl::integer("height", 512, "image height (montage: per tile)")
                   .range(16, 8192)
                   .with_unit("px"))
        .param(ParamDecl::choice("play", "one", {"one", "all", "montage"},
                                 "one: the phase given by 'phase'; all: every phase in turn; "
                                 "montage: all phases as a grid in one image"))
        .param(ParamDecl::integer("phase", 0,
                                  "the phase shown when play = one (clamped to the "
                                  "series)")
                   .range(0, 1000))
        .param(ParamDecl::integer("columns", 5, "montage columns").range(1, 100))
        .param(ParamDecl::real("azimuth", 30,
                               "camera azimuth about the head-foot axis, 0 = "
                               "anterior")
                   .range(-360, 360)
                   .with_unit("deg"))
        .param(ParamDecl::real("elevation", 20, "camera elevation toward the head")
                   .range(-89, 89)
                   .with_unit("deg"))
        .param(ParamDecl::real("distance", 1.0, "camera distance, 1 = the series fills the view")
                   .range(0.2, 20))
        .param(ParamDecl::real("fov", 30, "vertical field of view").range(5, 120).with_unit("deg"))
        .param(ParamDecl::string("color", "#d94d40", "surface colour, \"#rrggbb\" or \"r,g,b\""))
        .param(ParamDecl::string("background", "#16171c", "background colour"))
        .param(ParamDecl::boolean("edges", false, "draw triangle edges over the surface"))
        .param(ParamDecl::boolean("caption", true, "write the phase in the top-left corner"));
  }

  void configure(const Params& p) override {
    w_ = static_cast<int>(p.get_int("width"));
    h_ = static_cast<int>(p.get_int("height"));
    play_ = p.get_enum("play");
    phase_ = static_cast<int>(p.get_int("phase"));
    columns_ = static_cast<int>(p.get_int("columns"));
    cam_.azimuth_deg = p.get_float("azimuth");
    cam_.elevation_deg = p.get_float("elevation");
    cam_.distance = p.get_float("distance");
    cam_.fov_deg = p.get_float("fov");
    style_.color = parse_color(p.get_string("color"), "param 'color'");
    style_.background = parse_color(p.get_string("background"), "param 'background'");
    style_.edges = p.get_bool("edges");
    style_.caption = p.get_bool("caption");
  }
  ~MeshView() override { release(); }

  void process(Context& ctx) override {
    const Message& sm = ctx.input("series");
    const Message& mm = ctx.input("mesh");
    const void* now = !sm.empty() ? sm.payload.get() : !mm.empty() ? mm.payload.get() : nullptr;
    if (!now || now == last_) return;  // nothing new to show
    last_ = now;
    std::vector<Message> out;
    run_on_gl_thread([&] { out = render(sm, mm); });
    for (auto& m : out) {
      const EmitMeta meta{m.timestamp_ns, m.seq, m.set};
      ctx.emit("image", std::move(m), meta);
    }
  }
  void finish(Context&) override { release(); }

 private:
  // Renders on the GL thread; returns the images with the metadata to emit them with.
  std::vector<Message> render(const Message& sm, const Message& mm) {
    if (!gl_) gl_ = std::make_unique<OffscreenContext>();
    OffscreenContext::Current current(*gl_);
    if (!r_) r_ = std::make_unique<MeshViewRenderer>();
    std::vector<Message> out;
    const Message& trig = !sm.empty() ? sm : mm;
    auto add = [&](Image2D img, SetInfo set, std::uint64_t seq) {
      Message m = make_message<Image2D>(std::make_shared<const Image2D>(std::move(img)));
      m.timestamp_ns = trig.timestamp_ns;
      m.seq = seq;
      m.set = set;
      out.push_back(std::move(m));
    };
    int n = 1;
    if (!sm.empty()) {
      const auto s = sm.as<MeshSeries>();
      if (s->phases.empty()) throw std::runtime_error("input 'series': the series has no phases");
      r_->set_series(s);
      n = static_cast<int>(s->phases.size());
    } else {
      r_->set_mesh(mm.as<Mesh>());
    }
    const bool series = !sm.empty();
    if (play_ == "montage") {
      add(r_->render_montage(w_, h_, columns_, cam_, style_), trig.set, trig.seq);
    } else if (play_ == "all") {
      const std::uint64_t id = ++set_id_;
      for (int k = 0; k < n; ++k)
        add(r_->render(w_, h_, k, cam_, style_, caption(series, k, n)), SetInfo{id, k, n},
            trig.seq * 1000 + static_cast<std::uint64_t>(k));
    } else {
      const int k = std::min(phase_, n - 1);
      add(r_->render(w_, h_, k, cam_, style_, caption(series, k, n)), trig.set, trig.seq);
    }
    return out;
  }

  static std::string caption(bool series, int k, int n) {
    return series ? "PHASE " + std::to_string(k) + "/" + std::to_string(n) : "";
  }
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
  int w_ = 512, h_ = 512, phase_ = 0, columns_ = 5;
  std::string play_ = "one";
  OrbitCamera cam_;
  MeshViewStyle style_;
  const void* last_ = nullptr;
  std::uint64_t set_id_ = 0;
  std::unique_ptr<OffscreenContext> gl_;
  std::unique_ptr<MeshViewRenderer> r_;
};
CATHFLOW_REGISTER_NODE(MeshView);

}  // namespace
}  // namespace cathflow::render
