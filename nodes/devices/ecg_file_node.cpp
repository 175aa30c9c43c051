// nodes/devices/ecg_file_node.cpp — devices.EcgFile: plays an ECG record (WFDB, DICOM 12-lead ECG
// Waveform, CSV) as a timed stream of EcgSamples blocks of one lead.
#include <cmath>
#include <memory>

#include "core/graph/node.hpp"
#include "core/types/signals.hpp"
#include "nodes/devices/ecg_record.hpp"

namespace cathflow::devices {
namespace {

class EcgFile final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("devices.EcgFile",
                    "Plays an ECG record as a stream of sample blocks of one lead: WFDB records "
                    "(.hea header with comments, formats 212/16/80, gain, baseline, checksums "
                    "verified), the DICOM 12-lead ECG Waveform IOD (first multiplex group) or CSV "
                    "(optional header row of lead names, optional `time` column in seconds). "
                    "Sample i has the time start_s + i / sample rate. The blocks form one set (the "
                    "whole record), so consumers know its length and its end.")
        .output("ecg", "EcgSamples",
                "consecutive blocks of `block_s` seconds of the chosen lead, millivolts")
        .param(ParamDecl::path("path", "",
                               "the record: a WFDB .hea (or its name without "
                               "extension), a .dcm ECG Waveform file or a .csv file"))
        .param(ParamDecl::string("lead", "0",
                                 "the lead: a 0-based index or a lead name (WFDB signal "
                                 "description such as MLII, DICOM lead such as II, CSV column)"))
        .param(ParamDecl::choice("format", "auto", {"auto", "wfdb", "dicom", "csv"},
                                 "file format; auto decides by the extension"))
        .param(ParamDecl::real("block_s", 0.04,
                               "duration of one emitted block (latency of the consumers grows "
                               "with it)")
                   .range(0.001, 10)
                   .with_unit("s"))
        .param(ParamDecl::real("sample_rate_hz", 0,
                               "sample rate of a CSV file without a time column (ignored "
                               "otherwise; 0 = not given)")
                   .range(0, 100000)
                   .with_unit("Hz"))
        .param(ParamDecl::real("start_s", 0, "time of the first sample on the run clock")
                   .range(0, 1e9)
                   .with_unit("s"))
        .param(ParamDecl::real("duration_s", 0, "play only this much of the record (0 = all of it)")
                   .range(0, 1e9)
                   .with_unit("s"))
        .source();
  }

  void configure(const Params& p) override {
    const auto path = p.get_path("path");
    if (path.empty())
      throw std::runtime_error("param 'path': expected an ECG record file, found an empty path");
    const std::string f = p.get_enum("format");
    const EcgFormat fmt = f == "wfdb"    ? EcgFormat::Wfdb
                          : f == "dicom" ? EcgFormat::Dicom
                          : f == "csv"   ? EcgFormat::Csv
                                         : EcgFormat::Auto;
    EcgRecord rec = load_ecg(path, fmt, p.get_float("sample_rate_hz"));
    const std::size_t lead = rec.lead_index(p.get_string("lead"));
    fs_ = rec.sample_rate_hz;
    lead_name_ = rec.leads[lead];
    samples_ = std::move(rec.samples[lead]);
    const double dur = p.get_float("duration_s");
    if (dur > 0) {
      const auto n = static_cast<std::size_t>(std::llround(dur * fs_));
      if (n < samples_.size()) samples_.resize(n);
    }
    block_ = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::llround(p.get_float("block_s") * fs_)));
    start_ns_ = static_cast<std::int64_t>(std::llround(p.get_float("start_s") * 1e9));
    blocks_ = (samples_.size() + block_ - 1) / block_;
  }

  bool generate(Context& ctx) override {
    if (next_ >= samples_.size()) return false;
    const std::size_t n = std::min(block_, samples_.size() - next_);
    auto b = std::make_shared<EcgSamples>();
    b->sample_rate_hz = fs_;
    b->first_sample = next_;
    b->t0_ns =
        start_ns_ + static_cast<std::int64_t>(std::llround(static_cast<double>(next_) * 1e9 / fs_));
    b->leads = {lead_name_};
    b->samples.emplace_back(samples_.begin() + static_cast<std::ptrdiff_t>(next_),
                            samples_.begin() + static_cast<std::ptrdiff_t>(next_ + n));
    EmitMeta meta;
    meta.timestamp_ns = b->t0_ns;
    meta.seq = block_index_;
    meta.set.id = 1;
    meta.set.index = static_cast<std::int32_t>(block_index_);
    meta.set.size = static_cast<std::int32_t>(blocks_);
    ctx.emit("ecg", std::shared_ptr<const EcgSamples>(std::move(b)), meta);
    next_ += n;
    ++block_index_;
    ctx.progress(static_cast<double>(next_) / static_cast<double>(samples_.size()));
    return next_ < samples_.size();
  }

 private:
  double fs_ = 0;
  std::string lead_name_;
  std::vector<float> samples_;
  std::size_t block_ = 1, blocks_ = 0, next_ = 0;
  std::uint64_t block_index_ = 0;
  std::int64_t start_ns_ = 0;
};
CATHFLOW_REGISTER_NODE(EcgFile);

}  // namespace
}  // namespace cathflow::devices
