// nodes/io/cine_mri_node.cpp — `io.CineMri`: the cine MRI of a procedure graph, from the
// built-in phantom or from a DICOM series, chosen by a param, so one saved graph runs on the
// phantom by default and on the user's data with `--set mri.source=dicom --set mri.path=DIR`.
//
// It is the io.Phantom or io.DicomSeries node itself, created through the registry and driven
// with this node's context (both emit "volume" and use nothing else of the context but the out
// folder, warnings and progress), so behaviour, outputs and errors are exactly theirs.
#include <stdexcept>

#include "core/graph/node.hpp"
#include "nodes/io/phantom_dicom.hpp"

namespace cathflow::io {
namespace {

// The params handed to the inner node: every param of ours that it declares too.
json inner_values(const NodeDecl& inner, const Params& p) {
  json v = json::object();
  for (const auto& d : inner.params)
    if (d.name != kOnErrorParam && p.values().contains(d.name)) v[d.name] = p.values()[d.name];
  return v;
}

const NodeDecl& registered(const char* type) {
  const NodeDecl* d = NodeRegistry::instance().find(type);
  if (!d)
    throw std::logic_error(std::string("io.CineMri: node type ") + type + " is not registered");
  return *d;
}

class CineMri final : public Node {
 public:
  static NodeDecl declare() {
    // The realism params (realism = simple | patient and one per feature) are io.Phantom's.
    return add_realism_params(
        NodeDecl("io.CineMri",
                 "The cine MRI of a procedure: the built-in phantom (source = phantom, with "
                 "io.Phantom's params; writes truth.json into --out) or a DICOM cine series "
                 "(source = dicom: io.DicomSeries with `path`, `series`, `slice` and `strict`; run "
                 "`cathflow dicom-info PATH` first to see what a folder holds). Emits one Volume "
                 "per phase as one set, exactly as the chosen node does.")
            .source()
            .output("volume", "Volume", "one volume per cardiac phase, as a set")
            .param(ParamDecl::choice("source", "phantom", {"phantom", "dicom", "auto"},
                                     "where the images come from; auto = dicom when `path` is "
                                     "given, otherwise the phantom (graphs/plan.json: `--set "
                                     "mri.path=DIR` is all a patient's study needs)"))
            .param(ParamDecl::path("path", "",
                                   "source = dicom: a DICOM file, folder (searched "
                                   "recursively) or DICOMDIR"))
            .param(ParamDecl::string("series", "",
                                     "source = dicom: SeriesInstanceUID, SeriesNumber or part "
                                     "of the SeriesDescription; empty = the largest series"))
            .param(
                ParamDecl::integer("slice", -1,
                                   "source = dicom: -1 = all slices (every phase must have every "
                                   "slice); k >= 0 = only slice position k (0 = lowest along the "
                                   "normal), 2-D + time volumes of one slice")
                    .range(-1, 100000))
            .param(ParamDecl::boolean("strict", false,
                                      "source = dicom: corrupt or truncated files fail the node "
                                      "(otherwise they are skipped with a warning)"))
            // The phantom's main params (io.Phantom has the full set; these are passed on).
            .param(ParamDecl::choice("contrast", "enhanced", {"enhanced", "unenhanced"},
                                     "source = phantom: enhanced (bright blood pool) or "
                                     "unenhanced (SSFP-like, for the snake path)"))
            .param(
                ParamDecl::integer("phases", 20, "source = phantom: cardiac phases").range(1, 200))
            .param(ParamDecl::real("snr", 20, "source = phantom: blood-pool signal-to-noise ratio")
                       .range(0.5, 1e6))
            .param(ParamDecl::integer("seed", 1, "source = phantom: noise seed").range(0, 9e15))
            .param(ParamDecl::real("heart_rate_bpm", 70, "source = phantom: heart rate")
                       .range(20, 250)
                       .with_unit("bpm"))
            .param(
                ParamDecl::boolean("oblique", false, "source = phantom: oblique short-axis planes"))
            .param(ParamDecl::boolean("write_truth", true,
                                      "source = phantom: write truth.json into --out")));
  }

  void configure(const Params& p) override {
    source_ = p.get_enum("source");
    if (source_ == "auto") source_ = p.get_path("path").empty() ? "phantom" : "dicom";
    const NodeDecl& inner = registered(source_ == "dicom" ? "io.DicomSeries" : "io.Phantom");
    if (source_ == "dicom" && p.get_path("path").empty())
      throw std::invalid_argument(
          "param 'path': source is dicom but no path is given; expected a DICOM folder, file or "
          "DICOMDIR (see `cathflow dicom-info PATH`)");
    json values = inner_values(inner, p);
    if (source_ == "dicom") values["path"] = p.get_path("path").string();
    node_ = inner.factory();
    node_->configure(Params(inner, values, p.base_dir()));
  }
  bool generate(Context& ctx) override { return node_->generate(ctx); }
  void finish(Context& ctx) override {
    if (node_) node_->finish(ctx);
  }
  void interrupt() override {
    if (node_) node_->interrupt();
  }

 private:
  std::string source_;
  std::unique_ptr<Node> node_;
};
CATHFLOW_REGISTER_NODE(CineMri);

}  // namespace
}  // namespace cathflow::io
