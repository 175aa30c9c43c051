// nodes/io/phantom_node.cpp — `io.Phantom`: the synthetic beating-heart cine MRI as a source of
// Volume messages, one per cardiac phase, emitted as one set (phase i of N), so phases flow in
// parallel downstream. Writes truth.json (the analytic ground truth) into the run's --out folder,
// so graph outputs and their ground truth travel together.
//
// Scaling: the source is one stage (one generate() at a time), so it renders phases in batches
// of as many phases as the run has worker threads, the batch's phases in parallel (each phase
// has its own noise stream, so the volumes are bit-identical to rendering them one by one), and
// emits one phase per generate() call; downstream nodes work on emitted phases meanwhile.
#include <tbb/task_arena.h>

#include <algorithm>
#include <deque>
#include <functional>
#include <memory>
#include <stdexcept>
#include <vector>

#include "core/graph/node.hpp"
#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "core/sys/parallel.hpp"
#include "core/types/volume.hpp"
#include "nodes/io/phantom_dicom.hpp"

namespace cathflow::io {
namespace {

class Phantom final : public Node {
 public:
  static NodeDecl declare() {
    return add_realism_params(
        NodeDecl("io.Phantom",
                 "Synthetic 4-D cine MRI of a beating heart (LV blood pool inside a myocardial "
                 "wall, RV beside it; one heartbeat, EDV 130 ml, ESV 55 ml, end systole at 35 % "
                 "of the cycle). Emits one Volume per phase as one set (index = phase, seq = "
                 "phase), voxels as the phantom's DICOM files would store them (12-bit "
                 "integers), with partial-volume anti-aliasing and Rician noise. Deterministic "
                 "for a seed. With write_truth and a run --out folder, writes the analytic "
                 "ground truth to <out>/<truth_file> (format cathflow-phantom-truth). "
                 "realism = patient adds the anatomy and artefacts of real short-axis cine MRI "
                 "(each a param below, its value written to truth.json, which then also holds "
                 "the LV cavity masks, slice shifts and per-slice trigger times).")
            .source()
            .output("volume", "Volume",
                    "one volume per cardiac phase (LPS mm geometry, CineInfo with phase index, "
                    "trigger time, RR interval), as a set of `phases` messages")
            .param(ParamDecl::integer("phases", 20, "number of cardiac phases in the heartbeat")
                       .range(1, 200))
            .param(ParamDecl::integer("slices", 12, "number of short-axis slices").range(1, 1024))
            .param(ParamDecl::integer("matrix", 256, "image rows = columns").range(16, 1024))
            .param(ParamDecl::vec3("spacing", Vec3{1.5, 1.5, 8.0},
                                   "voxel spacing: column (x), row (y), slice (z)")
                       .range(0.1, 50)
                       .with_unit("mm"))
            .param(ParamDecl::boolean("oblique", false,
                                      "oblique short-axis planes (the heart's long axis tilted as "
                                      "in a real chest); otherwise axial planes"))
            .param(ParamDecl::choice("contrast", "enhanced", {"enhanced", "unenhanced"},
                                     "enhanced: bright blood pool, easy to threshold; unenhanced: "
                                     "SSFP-like weaker blood/myocardium contrast with a smooth "
                                     "intensity inhomogeneity"))
            .param(
                ParamDecl::real("snr", 20, "signal-to-noise ratio of the blood pool (Rician noise)")
                    .range(0.5, 1e6))
            .param(ParamDecl::integer("seed", 1, "random seed of the noise (and of the UIDs)")
                       .range(0, 9.0e15))
            .param(ParamDecl::real("heart_rate_bpm", 70, "heart rate; RR interval = 60000 / rate")
                       .range(20, 250)
                       .with_unit("bpm"))
            .param(ParamDecl::boolean("write_truth", true,
                                      "write the ground truth into the run's --out folder"))
            .param(ParamDecl::string("truth_file", "truth.json",
                                     "file name of the ground truth inside --out (plain name)")));
  }

  void configure(const Params& p) override {
    phantom::PhantomOptions o;
    o.phases = static_cast<int>(p.get_int("phases"));
    o.slices = static_cast<int>(p.get_int("slices"));
    o.matrix = static_cast<int>(p.get_int("matrix"));
    o.spacing = p.get_vec3("spacing");
    o.oblique = p.get_bool("oblique");
    o.contrast = p.get_enum("contrast");
    o.snr = p.get_float("snr");
    o.seed = static_cast<std::uint64_t>(p.get_int("seed"));
    o.heart_rate_bpm = p.get_float("heart_rate_bpm");
    try {
      read_realism_params(p, o);
      o.validate();
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("io.Phantom: ") + e.what());
    }
    model_ = std::make_unique<phantom::HeartModel>(o);
    write_truth_ = p.get_bool("write_truth");
    truth_file_ = p.get_string("truth_file");
    if (truth_file_.empty() || truth_file_.find('/') != std::string::npos || truth_file_ == "." ||
        truth_file_ == "..")
      throw std::invalid_argument(
          "io.Phantom: param 'truth_file': expected a plain file name, "
          "found '" +
          truth_file_ + "'");
    next_ = 0;
    ready_.clear();
    masks_.clear();
  }

  bool generate(Context& ctx) override {
    const int n = model_->phase_count();
    const bool realistic = !model_->options().is_simple();
    const bool truth = write_truth_ && !ctx.out_dir().empty();
    if (next_ == 0 && truth && !realistic) {
      std::filesystem::create_directories(ctx.out_dir());
      write_truth_file(*model_, ctx.out_dir() / truth_file_);
    }
    if (next_ >= n || ctx.stop_requested()) return false;
    if (ready_.empty()) {
      // Render the next batch of phases in parallel (one per worker thread of the run).
      const int batch = std::clamp(tbb::this_task_arena::max_concurrency(), 1, n - next_);
      std::vector<std::shared_ptr<const Volume>> vols(batch);
      if (realistic && truth) masks_.resize(n);
      cathflow::sys::parallel_for(0, batch, [&](int b) {
        vols[b] = std::make_shared<const Volume>(phantom::render_phase(
            *model_, next_ + b, realistic && truth ? &masks_[next_ + b] : nullptr));
      });
      ready_.assign(vols.begin(), vols.end());
      if (realistic && truth && next_ + batch == n) {
        std::filesystem::create_directories(ctx.out_dir());
        write_truth_file(*model_, ctx.out_dir() / truth_file_, &masks_);
        masks_.clear();
      }
    }
    auto v = ready_.front();
    ready_.pop_front();
    EmitMeta meta;
    meta.seq = static_cast<std::uint64_t>(next_);
    meta.timestamp_ns = ctx.now_ns();
    meta.set = SetInfo{std::hash<std::string>{}(ctx.node_id()), next_, n};
    ctx.emit("volume", v, meta);
    ++next_;
    ctx.progress(double(next_) / n);
    return next_ < n;
  }

 private:
  std::unique_ptr<phantom::HeartModel> model_;
  bool write_truth_ = true;
  std::string truth_file_ = "truth.json";
  int next_ = 0;
  std::deque<std::shared_ptr<const Volume>> ready_;  // rendered, not yet emitted (next_, ...)
  std::vector<phantom::CavityMasks> masks_;          // realism: per phase, until truth is written
};
CATHFLOW_REGISTER_NODE(Phantom);

}  // namespace
}  // namespace cathflow::io
