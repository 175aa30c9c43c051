// nodes/segmentation/threshold.cpp — segmentation.Threshold: binarises each phase volume with a
// grey-level threshold (the paper's contrast-enhanced path: blood pool brighter than the rest).
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/graph/node.hpp"
#include "core/types/volume.hpp"
#include "nodes/segmentation/binary_ops.hpp"

namespace cathflow {
namespace {

std::string phase_name(const CineInfo& c) {
  return "phase " + std::to_string(c.phase_index) + " of " + std::to_string(c.phase_count);
}
std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

class Threshold final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("segmentation.Threshold",
                    "Binarises each phase volume: voxels strictly above the level become the "
                    "label, all others background. The level is fixed in image units, a fraction "
                    "of the phase's intensity range, or chosen per phase by Otsu's method. A "
                    "result with no foreground or no background voxel is an error naming the "
                    "phase and the level.")
        .input("volume", "Volume", "one cardiac phase (any number of phases arrive in turn)")
        .output("labels", "LabelVolume",
                "the binary segmentation, same geometry and cine info as the input")
        .param(ParamDecl::choice("method", "otsu", {"fixed", "fraction", "otsu"},
                                 "fixed: `level` in image units; fraction: level = min + "
                                 "`level` x (max - min) of the phase; otsu: Otsu's level of the "
                                 "phase's histogram (1024 bins), `level` ignored"))
        .param(ParamDecl::real("level", 0.5,
                               "threshold: image units (method fixed) or fraction of the "
                               "intensity range in [0, 1] (method fraction)"))
        .param(
            ParamDecl::integer("label", 1, "label value given to foreground voxels").range(1, 255))
        .parallel();
  }

  void configure(const Params& p) override {
    method_ = p.get_enum("method");
    level_ = p.get_float("level");
    label_ = static_cast<std::uint8_t>(p.get_int("label"));
    if (method_ == "fraction" && (level_ < 0 || level_ > 1))
      throw std::invalid_argument(
          "param 'level': method 'fraction' expects a value in [0, 1], "
          "found " +
          num(level_));
  }

  void process(Context& ctx) override {
    const auto vol = ctx.in<Volume>("volume");
    if (vol->voxels.size() != vol->geom.voxel_count() || vol->voxels.empty())
      throw std::runtime_error(phase_name(vol->cine) + ": the volume holds " +
                               std::to_string(vol->voxels.size()) + " voxels, its geometry says " +
                               std::to_string(vol->geom.voxel_count()));
    const auto [lo, hi] = segmentation::intensity_range(*vol);
    double level = level_;
    std::string how;
    if (method_ == "fraction") {
      level = lo + level_ * (double(hi) - lo);
      how = "fraction " + num(level_) + " of [" + num(lo) + ", " + num(hi) + "] = " + num(level);
    } else if (method_ == "otsu") {
      level = segmentation::otsu_level(*vol);
      how = "Otsu level " + num(level) + " of range [" + num(lo) + ", " + num(hi) + "]";
    } else {
      how = "fixed level " + num(level) + " (image range [" + num(lo) + ", " + num(hi) + "])";
    }
    auto out = std::make_shared<LabelVolume>(segmentation::threshold_above(*vol, level, label_));
    const std::size_t fg = segmentation::count_foreground(*out);
    if (fg == 0)
      throw std::runtime_error(phase_name(vol->cine) + ": threshold " + how +
                               " leaves no foreground voxel (nothing is above the level)");
    if (fg == out->labels.size())
      throw std::runtime_error(phase_name(vol->cine) + ": threshold " + how +
                               " makes every voxel foreground (nothing is at or below the level)");
    ctx.info(phase_name(vol->cine) + ": " + how + "; " + std::to_string(fg) + " of " +
             std::to_string(out->labels.size()) + " voxels foreground");
    ctx.emit<LabelVolume>("labels", std::move(out));
  }

 private:
  std::string method_ = "otsu";
  double level_ = 0.5;
  std::uint8_t label_ = 1;
};
CATHFLOW_REGISTER_NODE(Threshold);

}  // namespace
}  // namespace cathflow
