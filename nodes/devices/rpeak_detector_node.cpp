// nodes/devices/rpeak_detector_node.cpp — devices.RPeakDetector: the streaming Pan–Tompkins-style
// QRS detector (qrs_detector.hpp) on a stream of EcgSamples blocks, emitting RPeak events.
#include <cmath>
#include <memory>
#include <optional>

#include "core/graph/node.hpp"
#include "core/types/signals.hpp"
#include "nodes/devices/qrs_detector.hpp"

namespace cathflow::devices {
namespace {

class RPeakDetector final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "devices.RPeakDetector",
               "Streaming QRS detector of the Pan-Tompkins family: 5-15 Hz band-pass, derivative, "
               "squaring, 150 ms moving-window integration, adaptive signal/noise thresholds, "
               "200 ms refractory period, T-wave discrimination by slope within 360 ms, "
               "search-back at 1.66 x the regular RR. Each R-peak is emitted when decided, "
               "back-dated to the R wave's own time (sub-sample precision), with the decision "
               "time (the time of the last sample of the block in which it was decided) and the "
               "running RR average of the last 8 beats. Learning phase: the first `learning_s` "
               "seconds initialise the thresholds; the beats in it are decided at its end. When "
               "the input blocks form a set (a finite record) shorter than `short_record_s`, the "
               "learning phase spans the whole record and every decision is made at its end "
               "(e.g. the 3.2 s ECG strip of an X-ray cine). A gap in the sample numbers (an "
               "unplugged lead, a device drop-out) of at most `max_gap_s` after the learning "
               "phase: the detector resumes at the next block with its learned thresholds and "
               "RR (no new learning phase, no R-R interval across the gap; a warning says so), "
               "so beats are detected again from the first QRS after the gap. A longer gap, a "
               "gap during learning, samples going backwards or a change of sample rate "
               "restart the detector with a new learning phase (with a warning).")
        .input("ecg", "EcgSamples", "consecutive ECG blocks (one or more leads)")
        .output("rpeaks", "RPeak",
                "one event per detected R wave; the message timestamp is the decision time")
        .param(
            ParamDecl::integer("lead", 0, "which lead of the blocks to use (0-based)").range(0, 63))
        .param(ParamDecl::real("learning_s", 2.0, "learning phase at the start of the stream")
                   .range(0.5, 30)
                   .with_unit("s"))
        .param(ParamDecl::real("short_record_s", 10.0,
                               "finite records shorter than this learn over the whole record")
                   .range(0, 3600)
                   .with_unit("s"))
        .param(ParamDecl::real("refractory_s", 0.2, "no second QRS within this time")
                   .range(0.1, 0.5)
                   .with_unit("s"))
        .param(ParamDecl::real("max_gap_s", 60,
                               "longest gap in the samples across which the detector keeps its "
                               "learned thresholds (0 = always restart)")
                   .range(0, 3600)
                   .with_unit("s"))
        .param(ParamDecl::real("searchback_factor", 1.66,
                               "search back when no QRS came within this many regular RRs")
                   .range(1.1, 3));
  }

  void configure(const Params& p) override {
    lead_ = static_cast<std::size_t>(p.get_int("lead"));
    learning_s_ = p.get_float("learning_s");
    short_record_s_ = p.get_float("short_record_s");
    refractory_s_ = p.get_float("refractory_s");
    searchback_ = p.get_float("searchback_factor");
    max_gap_s_ = p.get_float("max_gap_s");
  }

  void process(Context& ctx) override {
    const auto blk = ctx.in<EcgSamples>("ecg");
    if (lead_ >= blk->samples.size())
      throw std::runtime_error(
          "input 'ecg': param 'lead' " + std::to_string(lead_) + ": expected a lead index below " +
          std::to_string(blk->samples.size()) + ", found " + std::to_string(lead_));
    if (!(blk->sample_rate_hz > 0))
      throw std::runtime_error("input 'ecg': sample rate: expected > 0 Hz, found " +
                               std::to_string(blk->sample_rate_hz));
    const auto& x = blk->samples[lead_];
    if (det_ && blk->sample_rate_hz == det_->config().sample_rate_hz &&
        blk->first_sample > next_sample_ && !det_->learning() &&
        static_cast<double>(blk->first_sample - next_sample_) / blk->sample_rate_hz <= max_gap_s_) {
      const std::uint64_t missing = blk->first_sample - next_sample_;
      ctx.warn("ECG gap: samples " + std::to_string(next_sample_) + ".." +
               std::to_string(blk->first_sample - 1) + " (" +
               std::to_string(static_cast<double>(missing) / blk->sample_rate_hz) +
               " s) missing; the detector resumes with its learned thresholds");
      det_->resume_after_gap(missing);
      next_sample_ = blk->first_sample;
    }
    if (det_ && (blk->sample_rate_hz != det_->config().sample_rate_hz ||
                 blk->first_sample != next_sample_)) {
      ctx.warn("ECG discontinuity (expected sample " + std::to_string(next_sample_) + " at " +
               std::to_string(det_->config().sample_rate_hz) + " Hz, found sample " +
               std::to_string(blk->first_sample) + " at " + std::to_string(blk->sample_rate_hz) +
               " Hz): the detector restarts its learning phase");
      det_.reset();
    }
    if (!det_) {
      QrsDetectorConfig c;
      c.sample_rate_hz = blk->sample_rate_hz;
      c.learning_s = learning_s_;
      c.refractory_s = refractory_s_;
      c.searchback_factor = searchback_;
      const SetInfo& set = ctx.trigger().set;
      if (set.in_set() && set.size > 0 && !x.empty()) {
        // A finite record of `size` blocks like this one: learn over all of it when short.
        const double total_s = static_cast<double>(set.size) * x.size() / blk->sample_rate_hz;
        if (total_s < short_record_s_) c.learning_s = total_s + 1.0;
      }
      det_.emplace(c);
      base_sample_ = blk->first_sample;
      base_t0_ns_ = blk->t0_ns;
      fs_ = blk->sample_rate_hz;
    }
    out_.clear();
    det_->push(x, out_);
    next_sample_ = blk->first_sample + x.size();
    last_time_ns_ = time_ns(static_cast<double>(det_->samples_seen() - 1));
    const SetInfo& set = ctx.trigger().set;
    if (set.in_set() && set.index == set.size - 1) det_->finish(out_);
    emit_all(ctx);
  }

  void finish(Context& ctx) override {
    if (!det_) return;
    out_.clear();
    det_->finish(out_);
    emit_all(ctx);
  }

 private:
  std::int64_t time_ns(double detector_sample) const {
    return base_t0_ns_ + static_cast<std::int64_t>(std::llround(detector_sample * 1e9 / fs_));
  }

  void emit_all(Context& ctx) {
    for (const QrsDetection& d : out_) {
      auto r = std::make_shared<RPeak>();
      r->sample = base_sample_ + d.sample;
      r->time_ns = time_ns(d.position);
      r->decision_time_ns = last_time_ns_;
      r->rr_s = d.rr_s;
      EmitMeta meta;
      meta.timestamp_ns = r->decision_time_ns;
      meta.seq = seq_++;
      ctx.emit("rpeaks", std::shared_ptr<const RPeak>(std::move(r)), meta);
    }
    out_.clear();
  }

  std::size_t lead_ = 0;
  double learning_s_ = 2, short_record_s_ = 10, refractory_s_ = 0.2, searchback_ = 1.66,
         max_gap_s_ = 60;
  std::optional<QrsDetector> det_;
  std::vector<QrsDetection> out_;
  std::uint64_t next_sample_ = 0, base_sample_ = 0, seq_ = 0;
  std::int64_t base_t0_ns_ = 0, last_time_ns_ = 0;
  double fs_ = 0;
};
CATHFLOW_REGISTER_NODE(RPeakDetector);

}  // namespace
}  // namespace cathflow::devices
