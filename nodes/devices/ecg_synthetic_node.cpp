// nodes/devices/ecg_synthetic_node.cpp — devices.EcgSynthetic: a realistic synthetic ECG
// (ECGSYN-style dynamical model, ecgsyn.hpp) as a stream, with the true R-peak times.
#include <cmath>
#include <memory>
#include <optional>

#include "core/graph/node.hpp"
#include "core/types/signals.hpp"
#include "nodes/devices/ecgsyn.hpp"

namespace cathflow::devices {
namespace {

class EcgSynthetic final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "devices.EcgSynthetic",
               "A synthetic ECG from McSharry's dynamical model (ECGSYN): P, Q, R, S, T events on "
               "a limit cycle, heart-rate variability (Mayer wave 0.1 Hz and respiratory sinus "
               "arrhythmia 0.25 Hz), baseline wander, white noise, mains hum and optional "
               "premature ventricular (ectopic) beats with a compensatory pause. The true R-peak "
               "of each beat (the maximum of the noise-free signal) comes out on `truth`. "
               "Deterministic for a given seed.")
        .output("ecg", "EcgSamples", "blocks of `block_s` seconds, lead \"synthetic\", mV")
        .output("truth", "RPeak",
                "the true R-peak of each beat (time_ns exact; decision time = when known)")
        .param(ParamDecl::real("duration_s", 60, "length of the record (0 = endless)")
                   .range(0, 1e7)
                   .with_unit("s"))
        .param(
            ParamDecl::real("sample_rate_hz", 500, "sample rate").range(50, 20000).with_unit("Hz"))
        .param(ParamDecl::real("heart_rate_bpm", 70, "mean heart rate")
                   .range(20, 250)
                   .with_unit("bpm"))
        .param(ParamDecl::real("hrv_std_s", 0.02, "standard deviation of the RR intervals")
                   .range(0, 0.3)
                   .with_unit("s"))
        .param(ParamDecl::real("lf_hf", 0.5, "LF/HF power ratio of the variability").range(0, 20))
        .param(ParamDecl::real("noise_mv", 0.01, "white noise (standard deviation)")
                   .range(0, 5)
                   .with_unit("mV"))
        .param(ParamDecl::real("wander_mv", 0.1, "baseline wander amplitude")
                   .range(0, 5)
                   .with_unit("mV"))
        .param(ParamDecl::real("wander_hz", 0.25, "baseline wander frequency")
                   .range(0, 2)
                   .with_unit("Hz"))
        .param(ParamDecl::real("mains_mv", 0, "mains hum amplitude").range(0, 5).with_unit("mV"))
        .param(ParamDecl::real("mains_hz", 50, "mains frequency").range(1, 1000).with_unit("Hz"))
        .param(
            ParamDecl::real("ectopic_rate", 0, "probability that a beat is ectopic").range(0, 0.5))
        .param(ParamDecl::real("ectopic_prematurity", 0.35,
                               "how early an ectopic beat comes, as a fraction of the RR")
                   .range(0.05, 0.5))
        .param(ParamDecl::real("r_amplitude_mv", 1.2, "height of a normal R wave")
                   .range(0.01, 10)
                   .with_unit("mV"))
        .param(ParamDecl::integer("seed", 1, "random seed").range(0, 2147483647))
        .param(ParamDecl::real("block_s", 0.04, "duration of one emitted block")
                   .range(0.001, 10)
                   .with_unit("s"))
        .param(ParamDecl::real("start_s", 0, "time of the first sample on the run clock")
                   .range(0, 1e9)
                   .with_unit("s"))
        .source();
  }

  void configure(const Params& p) override {
    EcgSynConfig c;
    c.sample_rate_hz = p.get_float("sample_rate_hz");
    c.heart_rate_bpm = p.get_float("heart_rate_bpm");
    c.hrv_std_s = p.get_float("hrv_std_s");
    c.lf_hf = p.get_float("lf_hf");
    c.noise_mv = p.get_float("noise_mv");
    c.wander_mv = p.get_float("wander_mv");
    c.wander_hz = p.get_float("wander_hz");
    c.mains_mv = p.get_float("mains_mv");
    c.mains_hz = p.get_float("mains_hz");
    c.ectopic_rate = p.get_float("ectopic_rate");
    c.ectopic_prematurity = p.get_float("ectopic_prematurity");
    c.r_amplitude_mv = p.get_float("r_amplitude_mv");
    c.seed = static_cast<std::uint64_t>(p.get_int("seed"));
    syn_.emplace(c);
    fs_ = c.sample_rate_hz;
    const double dur = p.get_float("duration_s");
    total_ = dur > 0 ? static_cast<std::uint64_t>(std::llround(dur * fs_)) : 0;
    block_ = std::max<std::uint64_t>(
        1, static_cast<std::uint64_t>(std::llround(p.get_float("block_s") * fs_)));
    start_ns_ = static_cast<std::int64_t>(std::llround(p.get_float("start_s") * 1e9));
  }

  bool generate(Context& ctx) override {
    const std::uint64_t done = syn_->samples_generated();
    if (total_ > 0 && done >= total_) return false;
    const std::uint64_t n = total_ > 0 ? std::min(block_, total_ - done) : block_;
    auto b = std::make_shared<EcgSamples>();
    b->sample_rate_hz = fs_;
    b->first_sample = done;
    b->t0_ns = time_ns(static_cast<double>(done));
    b->leads = {"synthetic"};
    b->samples.emplace_back();
    syn_->generate(n, b->samples[0]);
    EmitMeta meta;
    meta.timestamp_ns = b->t0_ns;
    meta.seq = block_index_;
    if (total_ > 0) {
      meta.set.id = 1;
      meta.set.index = static_cast<std::int32_t>(block_index_);
      meta.set.size = static_cast<std::int32_t>((total_ + block_ - 1) / block_);
    }
    ++block_index_;
    ctx.emit("ecg", std::shared_ptr<const EcgSamples>(std::move(b)), meta);
    const auto& beats = syn_->beats();
    const std::int64_t known = time_ns(static_cast<double>(syn_->samples_generated() - 1));
    for (; beats_sent_ < beats.size(); ++beats_sent_) {
      auto r = std::make_shared<RPeak>();
      r->time_ns = time_ns(beats[beats_sent_].r_time_s * fs_);
      r->sample = static_cast<std::uint64_t>(std::llround(beats[beats_sent_].r_time_s * fs_));
      r->decision_time_ns = known;
      r->rr_s = beats_sent_ > 0 ? beats[beats_sent_].r_time_s - beats[beats_sent_ - 1].r_time_s : 0;
      EmitMeta tm;
      tm.timestamp_ns = known;
      tm.seq = beats_sent_;
      ctx.emit("truth", std::shared_ptr<const RPeak>(std::move(r)), tm);
    }
    if (total_ > 0) ctx.progress(static_cast<double>(syn_->samples_generated()) / total_);
    return total_ == 0 || syn_->samples_generated() < total_;
  }

  /// The generator (true beats for tests).
  const EcgSynthesizer* synthesizer() const { return syn_ ? &*syn_ : nullptr; }

 private:
  std::int64_t time_ns(double sample) const {
    return start_ns_ + static_cast<std::int64_t>(std::llround(sample * 1e9 / fs_));
  }
  std::optional<EcgSynthesizer> syn_;
  double fs_ = 500;
  std::uint64_t total_ = 0, block_ = 20, block_index_ = 0;
  std::size_t beats_sent_ = 0;
  std::int64_t start_ns_ = 0;
};
CATHFLOW_REGISTER_NODE(EcgSynthetic);

}  // namespace
}  // namespace cathflow::devices
