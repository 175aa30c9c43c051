// tests/reliability/overlay_faults_support.cpp — the test-only nodes of the overlay
// fault-injection tests (see overlay_faults_support.hpp).
#include "reliability/overlay_faults_support.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/graph/node.hpp"
#include "core/phantom/phantom_model.hpp"
#include "core/types/geometry.hpp"
#include "core/types/mesh.hpp"
#include "nodes/render/render_support.hpp"  // test meshes, warning_pixels

namespace cathflow::test {

FaultLog& fault_log() {
  static FaultLog log;
  return log;
}

GreenBlob green_blob(const Image2D& img) {
  GreenBlob b;
  double sx = 0, sy = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const auto* p = &img.pixels[(static_cast<std::size_t>(y) * img.width + x) * 3];
      if (p[1] > 150 && p[0] < 100 && p[2] < 100) {
        ++b.pixels;
        sx += x;
        sy += y;
      }
    }
  if (b.pixels > 0) {
    b.cx = sx / b.pixels;
    b.cy = sy / b.pixels;
  }
  return b;
}

bool has_warning(const nlohmann::json& status, const std::string& prefix) {
  for (const auto& w : status.at("warnings"))
    if (w.get<std::string>().rfind(prefix, 0) == 0) return true;
  return false;
}

namespace {

class MovingSeries final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.MovingSeries",
                    "test: the phantom's phase timing (trigger times, nominal RR), one "
                    "ellipsoid per phase in frame 'patient' whose size follows the phase")
        .source()
        .output("series", "MeshSeries", "the series, once at time 0")
        .param(ParamDecl::real("heart_rate_bpm", 70, "the acquisition's heart rate"));
  }
  void configure(const Params& p) override { bpm_ = p.get_float("heart_rate_bpm"); }
  bool generate(Context& ctx) override {
    phantom::PhantomOptions o;
    o.heart_rate_bpm = bpm_;
    const phantom::HeartModel heart(o);
    auto s = std::make_shared<MeshSeries>();
    const int n = heart.phase_count();
    for (int i = 0; i < n; ++i) {
      const double k = 1.0 - 0.3 * std::sin(3.14159265358979 * i / n);
      auto m =
          std::make_shared<Mesh>(ellipsoid({0, 0, 0}, {30 * k, 24 * k, 26 * k}, 32, 16, "patient"));
      m->phase_index = i;
      m->phase_count = n;
      s->phases.push_back(m);
      s->trigger_times_ms.push_back(heart.trigger_time_ms(i));
    }
    s->nominal_interval_ms = heart.nominal_interval_ms();
    EmitMeta meta;
    ctx.emit("series", std::shared_ptr<const MeshSeries>(std::move(s)), meta);
    return false;
  }

 private:
  double bpm_ = 70;
};
CATHFLOW_REGISTER_NODE(MovingSeries);

class Unplug final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.Unplug",
                    "test: forwards ECG blocks except those starting in [from_s, from_s + for_s)")
        .input("in", "EcgSamples", "ECG blocks")
        .output("out", "EcgSamples", "the blocks that got through")
        .param(ParamDecl::real("from_s", 5, "unplugged at").with_unit("s"))
        .param(ParamDecl::real("for_s", 5, "for this long").with_unit("s"));
  }
  void configure(const Params& p) override {
    from_ = static_cast<std::int64_t>(p.get_float("from_s") * 1e9);
    to_ = from_ + static_cast<std::int64_t>(p.get_float("for_s") * 1e9);
  }
  void process(Context& ctx) override {
    const auto b = ctx.in<EcgSamples>("in");
    if (b->t0_ns >= from_ && b->t0_ns < to_) return;
    ctx.emit("out", ctx.input("in"));
  }

 private:
  std::int64_t from_ = 0, to_ = 0;
};
CATHFLOW_REGISTER_NODE(Unplug);

class BlackFrames final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.BlackFrames", "test: dark 16-bit frames at a fixed rate")
        .source()
        .output("frames", "XrayFrame", "the frames")
        .param(ParamDecl::integer("width", 320, "px"))
        .param(ParamDecl::integer("height", 240, "px"))
        .param(ParamDecl::real("rate_hz", 30, "frames per second"))
        .param(ParamDecl::integer("count", 300, "frames"));
  }
  void configure(const Params& p) override {
    w_ = static_cast<int>(p.get_int("width"));
    h_ = static_cast<int>(p.get_int("height"));
    rate_ = p.get_float("rate_hz");
    count_ = p.get_int("count");
  }
  bool generate(Context& ctx) override {
    if (i_ >= count_) return false;
    auto f = std::make_shared<XrayFrame>();
    f->width = w_;
    f->height = h_;
    f->pixels.assign(static_cast<std::size_t>(w_) * h_, 2000);
    f->frame_number = static_cast<std::uint64_t>(i_);
    f->timestamp_ns = static_cast<std::int64_t>(std::llround(i_ * 1e9 / rate_));
    EmitMeta m;
    m.timestamp_ns = f->timestamp_ns;
    m.seq = static_cast<std::uint64_t>(i_);
    ctx.emit("frames", std::shared_ptr<const XrayFrame>(std::move(f)), m);
    return ++i_ < count_;
  }

 private:
  int w_ = 320, h_ = 240;
  double rate_ = 30;
  std::int64_t count_ = 0, i_ = 0;
};
CATHFLOW_REGISTER_NODE(BlackFrames);

class PoseProjection final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.PoseProjection",
                    "test: for every pose (valid or not) the base projection after the pose's "
                    "transform, with the pose's timestamp")
        .input("pose", "Pose", "poses")
        .latest_input("base", "Projection", "the C-arm projection (frame 'patient')")
        .output("projection", "Projection", "base after pose, frame 'patient'");
  }
  void process(Context& ctx) override {
    const auto pose = ctx.in<Pose>("pose");
    const auto base = ctx.in<Projection>("base");
    Transform t = pose->transform;
    t.from = "patient";
    t.to = base->from;
    ctx.emit("projection", std::make_shared<const Projection>(compose(t, *base)));
  }
};
CATHFLOW_REGISTER_NODE(PoseProjection);

void record(Context& ctx, bool with_truth) {
  FrameRecord r;
  r.t_ns = ctx.trigger().timestamp_ns;
  r.seq = ctx.trigger().seq;
  r.status = nlohmann::json::parse(*ctx.in<std::string>("status"));
  const auto img = ctx.in<Image2D>("image");
  r.warning_px = warning_pixels(*img);
  r.mesh = green_blob(*img);
  if (with_truth) {
    r.truth = *ctx.in<CardiacPhase>("truth");
    r.has_truth = true;
  }
  std::lock_guard l(fault_log().m);
  fault_log().frames.push_back(std::move(r));
}

class FrameLog final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.FrameLog", "test: records overlay status and image measures")
        .input("status", "String", "render.Overlay.status")
        .input("image", "Image2D", "render.Overlay.image");
  }
  void process(Context& ctx) override { record(ctx, false); }
};
CATHFLOW_REGISTER_NODE(FrameLog);

class FrameTruthLog final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.FrameTruthLog",
                    "test: records overlay status, image measures and the frame's true phase")
        .input("status", "String", "render.Overlay.status")
        .input("image", "Image2D", "render.Overlay.image")
        .input("truth", "CardiacPhase", "devices.XraySynthetic.true_phase");
  }
  void process(Context& ctx) override { record(ctx, true); }
};
CATHFLOW_REGISTER_NODE(FrameTruthLog);

class PeakLog final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.PeakLog", "test: records R-peak times")
        .input("in", "RPeak", "R-peaks");
  }
  void process(Context& ctx) override {
    std::lock_guard l(fault_log().m);
    fault_log().rpeaks.push_back(ctx.in<RPeak>("in")->time_ns);
  }
};
CATHFLOW_REGISTER_NODE(PeakLog);

}  // namespace
}  // namespace cathflow::test
