// nodes/devices/rpeak_csv_writer_node.cpp — devices.RPeakCsvWriter: writes the R-peaks it
// receives to a CSV file (columns sample,time_s,decision_time_s,rr_s), atomically at the end of
// the run.
#include <cstdio>
#include <memory>
#include <vector>

#include "core/graph/graph_io.hpp"
#include "core/graph/node.hpp"
#include "core/types/signals.hpp"

namespace cathflow::devices {
namespace {

class RPeakCsvWriter final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("devices.RPeakCsvWriter",
                    "Collects R-peak events and writes them, at the end of the run, to a CSV "
                    "file with the header `sample,time_s,decision_time_s,rr_s` (times in seconds "
                    "on the run clock, 6 decimals). The file is written atomically (temporary "
                    "file in the same folder, then rename), also when no peak came.")
        .input("rpeaks", "RPeak", "R-peak events, in order")
        .param(ParamDecl::string("file_name", "rpeaks.csv",
                                 "name of the file in the run's output folder (--out)"))
        .param(ParamDecl::path("path", "",
                               "full path of the file instead (overrides file_name and --out)"));
  }

  void configure(const Params& p) override {
    file_name_ = p.get_string("file_name");
    path_ = p.get_path("path");
    if (path_.empty() && (file_name_.empty() || file_name_.find('/') != std::string::npos))
      throw std::runtime_error("param 'file_name': expected a plain file name, found '" +
                               file_name_ + "'");
  }

  void process(Context& ctx) override { peaks_.push_back(*ctx.in<RPeak>("rpeaks")); }

  void finish(Context& ctx) override {
    std::filesystem::path target = path_;
    if (target.empty()) {
      if (ctx.out_dir().empty())
        throw std::runtime_error(
            "no output folder: expected --out DIR (or the param 'path'), "
            "found none; " +
            std::to_string(peaks_.size()) + " R-peaks were not written");
      target = ctx.out_dir() / file_name_;
    }
    std::string text = "sample,time_s,decision_time_s,rr_s\n";
    char line[128];
    for (const RPeak& r : peaks_) {
      std::snprintf(line, sizeof line, "%llu,%.6f,%.6f,%.6f\n",
                    static_cast<unsigned long long>(r.sample), r.time_ns * 1e-9,
                    r.decision_time_ns * 1e-9, r.rr_s);
      text += line;
    }
    if (!target.parent_path().empty()) std::filesystem::create_directories(target.parent_path());
    write_file_atomic(target, text);
    ctx.info("wrote " + std::to_string(peaks_.size()) + " R-peaks to " + target.string());
  }

 private:
  std::string file_name_;
  std::filesystem::path path_;
  std::vector<RPeak> peaks_;
};
CATHFLOW_REGISTER_NODE(RPeakCsvWriter);

}  // namespace
}  // namespace cathflow::devices
