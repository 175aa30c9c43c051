// io.LabelWriter — writes a segmentation (one LabelVolume per phase, a set) as one 4-D NIfTI-1
// file in patient geometry, so any viewer (3D Slicer, ITK-SNAP, nibabel) shows it over the cine.
#include <filesystem>
#include <stdexcept>

#include "core/graph/node.hpp"
#include "core/types/volume.hpp"
#include "nodes/io/nifti_volume.hpp"

namespace cathflow::io {
namespace {

namespace fs = std::filesystem;

class LabelWriter final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("io.LabelWriter",
                    "Writes the label volumes of a phase set (e.g. the LV cavity of every phase) "
                    "as one NIfTI-1 file: 3-D for one phase, 4-D (x, y, slice, phase) otherwise, "
                    "voxel values = labels, sform/qform from the DICOM geometry (RAS as NIfTI "
                    "wants), the time step = the nominal RR interval over the phase count. "
                    "Atomic (temporary file, then rename).")
        .collect_input("labels", "LabelVolume", "the label volumes, one per phase (a set)")
        .param(ParamDecl::string("path", "segmentation.nii.gz",
                                 "output file (.nii or .nii.gz); a relative path goes into the "
                                 "run's --out folder (or, without --out, beside the graph file)"));
  }
  void configure(const Params& p) override {
    const json& raw = p.raw("path");
    given_ = raw.is_string() ? fs::path(raw.get<std::string>()) : fs::path();
    if (given_.empty())
      throw std::invalid_argument(
          "param 'path': expected a .nii or .nii.gz file name, found an "
          "empty one");
    resolved_ = p.get_path("path");
  }
  void process(Context& ctx) override {
    const auto set = ctx.input_set("labels");
    std::vector<Volume> vols;
    double interval = 0;
    for (const auto& m : set) {
      const auto lv = m.as<LabelVolume>();
      Volume v;
      v.geom = lv->geom;
      v.cine = lv->cine;
      v.voxels.assign(lv->labels.begin(), lv->labels.end());
      interval = lv->cine.nominal_interval_ms;
      vols.push_back(std::move(v));
    }
    if (vols.empty()) throw std::invalid_argument("input 'labels': an empty set");
    const fs::path path =
        given_.is_relative() && !ctx.out_dir().empty() ? ctx.out_dir() / given_ : resolved_;
    std::error_code ec;
    if (!path.parent_path().empty()) fs::create_directories(path.parent_path(), ec);
    write_nifti(path, vols, interval > 0 ? interval / static_cast<double>(vols.size()) : 0);
    ctx.info("wrote " + path.string() + " (" + std::to_string(vols.size()) + " phase(s))");
  }

 private:
  fs::path given_, resolved_;
};
CATHFLOW_REGISTER_NODE(LabelWriter);

}  // namespace
}  // namespace cathflow::io
