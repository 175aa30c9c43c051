// nodes/devices/xa_playback_node.cpp — devices.XaPlayback: plays a DICOM XA multi-frame at its
// FrameTime, with its embedded ECG curve and R-wave pointers as ECG and R-peak streams.
#include <cmath>
#include <memory>
#include <optional>

#include "core/graph/node.hpp"
#include "core/types/image.hpp"
#include "core/types/signals.hpp"
#include "nodes/devices/xa_cine.hpp"

namespace cathflow::devices {
namespace {

class XaPlayback final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "devices.XaPlayback",
               "Plays a DICOM X-ray angiography multi-frame (through DCMTK, with its JPEG, "
               "JPEG-LS and RLE codecs) frame by frame; frame i (0-based) has the time "
               "start_s + i x FrameTime. When the file embeds an ECG curve (retired group 5000, "
               "type ECG) it comes out as one EcgSamples block per frame, spread evenly over the "
               "cine (points / (frames x FrameTime) samples per second; vendor units, "
               "uncalibrated), and the R-wave pointers (0028,6040; 1-based frame numbers) as "
               "R-peaks at their frames' times. All three streams are finite sets.")
        .output("frames", "XrayFrame", "the frames, 8 or 16 bits")
        .output("ecg", "EcgSamples", "the embedded ECG, one block per frame (none if absent)")
        .output("rpeaks", "RPeak", "the R-wave pointer frames as R-peaks (none if absent)")
        .param(ParamDecl::path("path", "", "the DICOM XA multi-frame file"))
        .param(ParamDecl::real("start_s", 0, "time of the first frame on the run clock")
                   .range(0, 1e9)
                   .with_unit("s"))
        .param(ParamDecl::integer("loops", 1, "times to play the cine (0 = endlessly)")
                   .range(0, 1000000))
        .source();
  }

  void configure(const Params& p) override {
    const auto path = p.get_path("path");
    if (path.empty())
      throw std::runtime_error("param 'path': expected a DICOM XA file, found an empty path");
    cine_ = load_xa_cine(path, true);
    start_ns_ = static_cast<std::int64_t>(std::llround(p.get_float("start_s") * 1e9));
    loops_ = static_cast<int>(p.get_int("loops"));
  }

  bool generate(Context& ctx) override {
    const int nf = cine_->frame_count;
    const std::uint64_t total = static_cast<std::uint64_t>(nf) * (loops_ > 0 ? loops_ : 1);
    if (loops_ > 0 && index_ >= total) return false;
    const int f = static_cast<int>(index_ % nf);
    const double ft_ns = cine_->frame_time_ms * 1e6;
    const std::int64_t t = start_ns_ + static_cast<std::int64_t>(std::llround(index_ * ft_ns));
    const bool finite = loops_ > 0;
    SetInfo set;
    if (finite) {
      set.id = 1;
      set.index = static_cast<std::int32_t>(index_);
      set.size = static_cast<std::int32_t>(total);
    }
    auto fr = std::make_shared<XrayFrame>();
    fr->width = cine_->width;
    fr->height = cine_->height;
    fr->bits = cine_->bits;
    fr->pixels = cine_->frames[f];
    fr->frame_number = index_;
    fr->timestamp_ns = t;
    ctx.emit("frames", std::shared_ptr<const XrayFrame>(std::move(fr)), EmitMeta{t, index_, set});
    if (!cine_->ecg.empty()) {
      const std::size_t per = cine_->ecg.size() / nf;
      const std::size_t a = static_cast<std::size_t>(f) * per;
      const std::size_t b = f == nf - 1 ? cine_->ecg.size() : a + per;
      auto e = std::make_shared<EcgSamples>();
      e->sample_rate_hz = cine_->ecg_rate_hz;
      e->first_sample = static_cast<std::uint64_t>(index_ / nf) * cine_->ecg.size() + a;
      e->t0_ns = start_ns_ +
                 static_cast<std::int64_t>(std::llround(e->first_sample * 1e9 / e->sample_rate_hz));
      e->leads = {"ECG"};
      e->samples.emplace_back(cine_->ecg.begin() + a, cine_->ecg.begin() + b);
      SetInfo es = set;
      if (finite) es.id = 2;
      ctx.emit("ecg", std::shared_ptr<const EcgSamples>(std::move(e)), EmitMeta{t, index_, es});
    }
    for (int rw : cine_->r_wave_frames) {
      if (rw - 1 != f) continue;
      auto r = std::make_shared<RPeak>();
      r->time_ns = t;
      r->decision_time_ns = t;
      r->sample = cine_->ecg.empty() ? 0 : static_cast<std::uint64_t>(f) * (cine_->ecg.size() / nf);
      r->rr_s = rr_s();
      ctx.emit("rpeaks", std::shared_ptr<const RPeak>(std::move(r)), EmitMeta{t, rpeak_seq_++, {}});
    }
    ++index_;
    if (finite) ctx.progress(static_cast<double>(index_) / total);
    return !finite || index_ < total;
  }

 private:
  double rr_s() const {
    const auto& p = cine_->r_wave_frames;
    if (p.size() < 2) return 0;
    return (p.back() - p.front()) * cine_->frame_time_ms / 1000.0 / (p.size() - 1);
  }
  std::optional<XaCine> cine_;
  std::int64_t start_ns_ = 0;
  int loops_ = 1;
  std::uint64_t index_ = 0, rpeak_seq_ = 0;
};
CATHFLOW_REGISTER_NODE(XaPlayback);

}  // namespace
}  // namespace cathflow::devices
