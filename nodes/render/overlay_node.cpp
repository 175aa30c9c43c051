// render.Overlay — the procedure view: each live X-ray frame with the mesh of the phase computed
// for that frame drawn over it through the registration's projection, an ECG strip with R-peak
// markers and the current phase, and plain warnings when ECG, frames or tracking are stale.
// Drawing is in overlay.hpp (shared with the editor); this file holds the node, the ECG history
// and the staleness rules. Each frame's warnings also go out as JSON on `status`, so what the
// image says can be logged, recorded and checked without reading pixels.
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/signals.hpp"
#include "nodes/render/gl.hpp"
#include "nodes/render/overlay.hpp"

namespace cathflow::render {
namespace {

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// The last seconds of one ECG lead, assembled from the blocks the node sees (a block it did not
// see leaves a gap, drawn as a break in the trace).
class EcgHistory {
 public:
  void add(const EcgSamples& b, std::size_t lead, double keep_s) {
    if (b.sample_rate_hz <= 0 || lead >= b.samples.size()) return;
    const auto& s = b.samples[lead];
    if (rate_ != b.sample_rate_hz || b.first_sample + s.size() <= base_ ||
        (have_ && b.first_sample < base_)) {
      mv_.clear();
      base_ = b.first_sample;
      have_ = false;
    }
    rate_ = b.sample_rate_hz;
    if (!have_) {
      base_ = b.first_sample;
      have_ = true;
    }
    t_base_s_ = b.t0_ns * 1e-9 - static_cast<double>(b.first_sample - base_) / rate_;
    const std::uint64_t end = base_ + mv_.size();
    if (b.first_sample > end) mv_.insert(mv_.end(), b.first_sample - end, std::nanf(""));
    for (std::size_t i = 0; i < s.size(); ++i) {
      const std::uint64_t k = b.first_sample + i;
      if (k < base_ + mv_.size())
        mv_[k - base_] = s[i];
      else
        mv_.push_back(s[i]);
    }
    last_end_s_ = b.t0_ns * 1e-9 + s.size() / rate_;
    const std::size_t keep = static_cast<std::size_t>(keep_s * rate_) + 1;
    while (mv_.size() > keep) {
      mv_.pop_front();
      ++base_;
      t_base_s_ += 1.0 / rate_;
    }
    lead_name_ = lead < b.leads.size() ? b.leads[lead] : "";
  }
  bool empty() const { return mv_.empty(); }
  double last_end_s() const { return last_end_s_; }
  void fill(EcgStrip& e) const {
    e.mv.assign(mv_.begin(), mv_.end());
    e.t_first_s = t_base_s_;
    e.sample_rate_hz = rate_;
    e.lead = lead_name_;
  }

 private:
  std::deque<float> mv_;
  std::uint64_t base_ = 0;
  double rate_ = 0, t_base_s_ = 0, last_end_s_ = 0;
  bool have_ = false;
  std::string lead_name_;
};

class Overlay final : public Node {
 public:
  static NodeDecl declare() {
    InputDecl series{"series", "MeshSeries",
                     "the phase meshes (held; uploaded to the GPU once per series, one buffer per "
                     "phase). Until one arrives frames are shown without a mesh and a warning",
                     InputPolicy::Latest, true};
    InputDecl proj{"projection", "Projection",
                   "the 3x4 projection from the meshes' frame to detector pixels (held; newest "
                   "used). Its 'from' frame must be the meshes' frame",
                   InputPolicy::Latest, true};
    return NodeDecl("render.Overlay",
                    "Draws each X-ray frame as a texture with window/level (8- or 16-bit data), "
                    "then the mesh of the cardiac phase computed for that very frame (matched by "
                    "sequence number) through the projection, whose pixel centres match the "
                    "registration's convention exactly (u right, v down, (0,0) the centre of "
                    "the first pixel), as a translucent surface, a wireframe or a silhouette "
                    "outline; then an ECG strip with R-peak markers, the phase, and plain "
                    "warnings when the ECG, the frames or the tracking are stale (a frame with the "
                    "previous one's acquisition time and number is that frame held by a stalled "
                    "source: FRAMES STALLED). Outputs the "
                    "composed frame (RGB, the frame's size). Renders offscreen (EGL, no display "
                    "needed).")
        .input("frame", "XrayFrame", "the live X-ray frames")
        .input("phase", "CardiacPhase",
               "the phase for each frame (devices.CardiacPhase), matched to its frame by "
               "sequence number")
        .input(std::move(series))
        .input(std::move(proj))
        .optional_input("ecg", "EcgSamples",
                        "ECG blocks for the strip (newest held; blocks not seen leave gaps)")
        .optional_input("rpeaks", "RPeak", "detected R-peaks, marked on the strip (newest held)")
        .optional_input("pose", "Pose",
                        "the tracked pose behind the projection: 'valid' false (tracking lost) "
                        "or older than tracking_max_age_s (stale) shows a tracking warning "
                        "and freezes the mesh at the last projection that came while tracking "
                        "was good (projections arriving meanwhile are not used)")
        .output("image", "Image2D", "the composed frame, RGB 8 bit, the frame's size")
        .output("status", "String",
                "per frame, what the image shows, as JSON: {\"t_s\" frame time, \"seq\", "
                "\"frame_number\", \"held\" (the previous frame again: a source's last-image "
                "hold), \"drawn_at_s\" (run clock when drawn, live runs; else null), "
                "\"phase\", \"phase_count\", \"phase_stale\" (fallback phase), "
                "\"drawn_phase\" (-1 = no mesh), \"tracking\" (\"ok\", \"lost\", "
                "\"stale\" or \"none\" without a pose), \"projection_t_s\" (time of the "
                "projection drawn with; null = none), \"warnings\" (the red texts, in order)}")
        .param(ParamDecl::choice("mode", "surface",
                                 {"surface", "wireframe", "outline", "surface_outline"},
                                 "how the mesh is drawn: translucent lit surface, triangle edges, "
                                 "silhouette outline, or surface with outline"))
        .param(ParamDecl::string("color", "#ff5a40", "mesh colour, \"#rrggbb\" or \"r,g,b\""))
        .param(ParamDecl::real("opacity", 0.4, "mesh opacity (surface and wireframe)").range(0, 1))
        .param(ParamDecl::integer("line_width", 2, "outline thickness").range(1, 8).with_unit("px"))
        .param(ParamDecl::real("window", 0,
                               "display window width in raw pixel units; 0 = the frame's whole "
                               "bit range (256 for 8-bit, 65536 for 16-bit frames)")
                   .range(0, 65536))
        .param(ParamDecl::real("level", 0,
                               "display window centre in raw pixel units (used when "
                               "window > 0)")
                   .range(-65536, 131072))
        .param(ParamDecl::boolean("invert", false, "draw high pixel values dark"))
        .param(ParamDecl::boolean("show_ecg", true,
                                  "draw the ECG strip (when the ecg input is connected)"))
        .param(ParamDecl::real("ecg_window_s", 4, "seconds of ECG shown on the strip")
                   .range(0.5, 30)
                   .with_unit("s"))
        .param(
            ParamDecl::integer("ecg_lead", 0, "which lead of the ECG blocks to draw").range(0, 63))
        .param(ParamDecl::real("ecg_max_age_s", 1.0,
                               "warn when the newest ECG sample is older than this at the frame's "
                               "time (0 = never)")
                   .range(0, 60)
                   .with_unit("s"))
        .param(ParamDecl::real("frame_max_age_s", 0.5,
                               "live runs: warn when a frame is drawn later than this after its "
                               "acquisition (0 = never)")
                   .range(0, 60)
                   .with_unit("s"))
        .param(ParamDecl::real("frame_gap_s", 1.0,
                               "warn when this frame follows the previous one after more than "
                               "this (frames interrupted; 0 = never)")
                   .range(0, 60)
                   .with_unit("s"))
        .param(ParamDecl::real("tracking_max_age_s", 0,
                               "warn when the pose (or, without a pose input, the projection) is "
                               "older than this at the frame's time (0 = never: a fixed C-arm)")
                   .range(0, 60)
                   .with_unit("s"))
        .param(ParamDecl::boolean("caption", true, "draw the phase caption (top left)"));
  }

  void configure(const Params& p) override {
    style_.mode = overlay_mode_from_string(p.get_enum("mode"));
    style_.color = parse_color(p.get_string("color"), "param 'color'");
    style_.opacity = static_cast<float>(p.get_float("opacity"));
    style_.line_width = static_cast<int>(p.get_int("line_width"));
    style_.window = p.get_float("window");
    style_.level = p.get_float("level");
    style_.invert = p.get_bool("invert");
    show_ecg_ = p.get_bool("show_ecg");
    ecg_window_s_ = p.get_float("ecg_window_s");
    ecg_lead_ = static_cast<std::size_t>(p.get_int("ecg_lead"));
    ecg_max_age_s_ = p.get_float("ecg_max_age_s");
    frame_max_age_s_ = p.get_float("frame_max_age_s");
    frame_gap_s_ = p.get_float("frame_gap_s");
    tracking_max_age_s_ = p.get_float("tracking_max_age_s");
    caption_ = p.get_bool("caption");
  }

  ~Overlay() override { release(); }

  void process(Context& ctx) override {
    const auto frame = ctx.in<XrayFrame>("frame");
    const auto phase = ctx.in<CardiacPhase>("phase");
    const Message& fm = ctx.input("frame");
    const double t_frame =
        (frame->timestamp_ns != 0 ? frame->timestamp_ns : fm.timestamp_ns) * 1e-9;
    OverlayText text;

    // Mesh series and projection.
    std::shared_ptr<const MeshSeries> series;
    if (ctx.has_input("series")) series = ctx.in<MeshSeries>("series");
    std::shared_ptr<const Projection> proj;
    std::int64_t proj_t_ns = 0;
    if (ctx.has_input("projection")) {
      proj = ctx.in<Projection>("projection");
      proj_t_ns = ctx.input("projection").timestamp_ns;
    }
    // Tracking: lost (pose not valid) or stale (pose too old) freezes the mesh at the last
    // projection that came while tracking was good.
    const char* tracking = "none";
    std::string tracking_warning;
    if (ctx.has_input("pose")) {
      const auto pose = ctx.in<Pose>("pose");
      const double age = t_frame - ctx.input("pose").timestamp_ns * 1e-9;
      tracking = "ok";
      if (!pose->valid) {
        tracking = "lost";
        tracking_warning = "TRACKING LOST: POSE FROZEN";
      } else if (tracking_max_age_s_ > 0 && age > tracking_max_age_s_) {
        tracking = "stale";
        tracking_warning = "TRACKING STALE: " + fmt("%.1f", age) + " S OLD, POSE FROZEN";
      }
    } else if (proj && tracking_max_age_s_ > 0) {
      const double age = t_frame - proj_t_ns * 1e-9;
      if (age > tracking_max_age_s_)
        tracking_warning = "TRACKING STALE: " + fmt("%.1f", age) + " S OLD";
    }
    if (std::string_view(tracking) == "ok" || std::string_view(tracking) == "none") {
      held_proj_ = proj;
      held_proj_t_ns_ = proj_t_ns;
    } else if (held_proj_) {
      proj = held_proj_;
      proj_t_ns = held_proj_t_ns_;
    }
    int draw_phase = -1;
    if (!series) {
      text.warnings.push_back("NO MESH SERIES YET");
    } else if (!proj) {
      text.warnings.push_back("NO PROJECTION (REGISTRATION) YET");
    } else {
      for (std::size_t i = 0; i < series->phases.size(); ++i)
        if (series->phases[i] && series->phases[i]->frame != proj->from)
          throw std::runtime_error(
              "input 'series': phase " + std::to_string(i) + " is in frame '" +
              series->phases[i]->frame + "' but input 'projection' maps frame '" + proj->from +
              "': add the transform between them (registration chain) before the overlay");
      if (phase->phase_index < 0 ||
          static_cast<std::size_t>(phase->phase_index) >= series->phases.size()) {
        const std::string w = "PHASE " + std::to_string(phase->phase_index) +
                              " NOT IN THE SERIES (" + std::to_string(series->phases.size()) +
                              " PHASES)";
        text.warnings.push_back(w);
        warn_once(ctx, w);
      } else {
        draw_phase = phase->phase_index;
      }
      if (phase->phase_count > 0 &&
          static_cast<std::size_t>(phase->phase_count) != series->phases.size())
        warn_once(ctx, "input 'phase' counts " + std::to_string(phase->phase_count) +
                           " phases but the series has " + std::to_string(series->phases.size()));
    }
    if (caption_) {
      text.phase_caption = "PHASE " + std::to_string(phase->phase_index) + "/" +
                           std::to_string(phase->phase_count) + "  " +
                           fmt("%.0f%%", 100.0 * phase->cycle_fraction);
      if (phase->stale) text.phase_caption += "  FALLBACK";
    }

    // ECG.
    if (ctx.has_input("ecg")) {
      const Message& em = ctx.input("ecg");
      if (em.payload.get() != last_ecg_) {
        last_ecg_ = em.payload.get();
        history_.add(*em.as<EcgSamples>(), ecg_lead_, ecg_window_s_ + 1.0);
      }
    }
    if (ctx.has_input("rpeaks")) {
      const auto r = ctx.in<RPeak>("rpeaks");
      if (rpeaks_.empty() || rpeaks_.back() != r->time_ns) {
        if (!rpeaks_.empty() && r->time_ns < rpeaks_.back()) rpeaks_.clear();  // restarted
        rpeaks_.push_back(r->time_ns);
      }
      while (rpeaks_.size() > 64) rpeaks_.pop_front();
    }
    if (phase->stale) text.warnings.push_back("NO ECG SYNC: FALLBACK PHASE");
    if (ctx.has_input("ecg") && ecg_max_age_s_ > 0 && !history_.empty() &&
        t_frame - history_.last_end_s() > ecg_max_age_s_)
      text.warnings.push_back("ECG STALE: " + fmt("%.1f", t_frame - history_.last_end_s()) +
                              " S OLD");

    // Frames. A frame with the (non-zero) acquisition time and number of the previous one is that
    // frame held by its source (a stalled grabber's last-image hold): marked as such, never as
    // live.
    const bool held = have_prev_frame_ && frame->timestamp_ns != 0 &&
                      frame->timestamp_ns == prev_frame_ns_ &&
                      frame->frame_number == prev_frame_number_;
    if (held) {
      text.warnings.push_back(ctx.is_live()
                                  ? "FRAMES STALLED: NO NEW FRAME FOR " +
                                        fmt("%.0f", (ctx.now_ns() * 1e-9 - t_frame) * 1000) + " MS"
                                  : std::string("FRAMES STALLED: LAST FRAME HELD"));
    } else {
      if (ctx.is_live() && frame_max_age_s_ > 0) {
        const double delay = ctx.now_ns() * 1e-9 - t_frame;
        if (delay > frame_max_age_s_)
          text.warnings.push_back("FRAME DELAYED: " + fmt("%.0f", delay * 1000) + " MS");
      }
      if (frame_gap_s_ > 0 && have_prev_frame_ && t_frame - prev_frame_s_ > frame_gap_s_)
        text.warnings.push_back("FRAMES INTERRUPTED: " + fmt("%.1f", t_frame - prev_frame_s_) +
                                " S GAP");
    }
    have_prev_frame_ = true;
    prev_frame_s_ = t_frame;
    prev_frame_ns_ = frame->timestamp_ns;
    prev_frame_number_ = frame->frame_number;

    // Tracking (decided above, with the projection).
    if (!tracking_warning.empty()) text.warnings.push_back(tracking_warning);

    EcgStrip strip;
    const bool draw_strip = show_ecg_ && !history_.empty();
    if (draw_strip) {
      history_.fill(strip);
      strip.now_s = t_frame;
      strip.window_s = ecg_window_s_;
      for (auto r : rpeaks_) strip.rpeak_times_s.push_back(r * 1e-9);
    }
    std::vector<std::string> geo;
    Image2D img;
    run_on_gl_thread([&] {
      if (!gl_) gl_ = std::make_unique<OffscreenContext>();
      OffscreenContext::Current current(*gl_);
      if (!renderer_) renderer_ = std::make_unique<OverlayRenderer>();
      if (series) renderer_->set_series(series);  // uploads once per series
      img = renderer_->render(*frame, proj.get(), draw_phase, style_, draw_strip ? &strip : nullptr,
                              text, &geo);
    });
    for (const auto& g : geo) warn_once(ctx, g);
    ctx.emit("image", std::make_shared<const Image2D>(std::move(img)));
    {
      nlohmann::ordered_json st;
      st["t_s"] = t_frame;
      st["seq"] = fm.seq;
      st["frame_number"] = frame->frame_number;
      st["held"] = held;
      st["drawn_at_s"] = ctx.is_live() ? nlohmann::ordered_json(ctx.now_ns() * 1e-9) : nullptr;
      st["phase"] = phase->phase_index;
      st["phase_count"] = phase->phase_count;
      st["phase_stale"] = phase->stale;
      st["drawn_phase"] = draw_phase;
      st["tracking"] = tracking;
      st["projection_t_s"] = proj ? nlohmann::ordered_json(proj_t_ns * 1e-9) : nullptr;
      st["warnings"] = text.warnings;
      ctx.emit("status", std::make_shared<const std::string>(st.dump()));
    }
  }

  void finish(Context&) override { release(); }

 private:
  void warn_once(Context& ctx, const std::string& w) {
    if (w != last_warning_) ctx.warn(w);
    last_warning_ = w;
  }
  void release() {
    if (!gl_) return;
    run_on_gl_thread([&] {
      if (renderer_) {
        OffscreenContext::Current current(*gl_);
        renderer_.reset();
      }
      gl_.reset();
    });
  }

  OverlayStyle style_;
  bool show_ecg_ = true, caption_ = true;
  double ecg_window_s_ = 4, ecg_max_age_s_ = 1, frame_max_age_s_ = 0.5, frame_gap_s_ = 1,
         tracking_max_age_s_ = 0;
  std::size_t ecg_lead_ = 0;
  std::unique_ptr<OffscreenContext> gl_;
  std::unique_ptr<OverlayRenderer> renderer_;
  const void* last_ecg_ = nullptr;
  EcgHistory history_;
  std::deque<std::int64_t> rpeaks_;
  bool have_prev_frame_ = false;
  double prev_frame_s_ = 0;
  std::int64_t prev_frame_ns_ = 0;
  std::uint64_t prev_frame_number_ = 0;
  std::string last_warning_;
  std::shared_ptr<const Projection> held_proj_;  // the last projection while tracking was good
  std::int64_t held_proj_t_ns_ = 0;
};
CATHFLOW_REGISTER_NODE(Overlay);

}  // namespace
}  // namespace cathflow::render
