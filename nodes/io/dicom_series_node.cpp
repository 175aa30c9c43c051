// nodes/io/dicom_series_node.cpp — `io.DicomSeries`: reads a DICOM cine series (file, folder or
// DICOMDIR) through DCMTK and emits one Volume per cardiac phase as one set. The assembly logic
// lives in dicom_series.hpp (scan -> assemble -> load) so it can be tested and fuzzed on its own.
#include <functional>
#include <memory>
#include <stdexcept>

#include "core/graph/node.hpp"
#include "core/types/volume.hpp"
#include "nodes/io/dicom_series.hpp"

namespace cathflow::io {
namespace {

class DicomSeries final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "io.DicomSeries",
               "Reads a DICOM cine MR series (DCMTK). Groups files by SeriesInstanceUID, sorts "
               "slices "
               "by their position along the slice normal (never by InstanceNumber or file name), "
               "groups phases by TriggerTime (or the enhanced multi-frame Nominal Cardiac Trigger "
               "Delay Time; trigger times counted from the first trigger are mapped into the "
               "cycle), "
               "applies RescaleSlope/Intercept and decodes every transfer syntax DCMTK supports "
               "(JPEG 2000 is refused with a clear error). Emits one Volume per phase as one set, "
               "in LPS mm, with the series metadata. Geometry problems, incomplete phases and "
               "corrupt files are reported naming files and tags.")
        .source()
        .output("volume", "Volume",
                "one volume per cardiac phase (index = phase, ordered by trigger time), voxels "
                "rescaled, index -> patient matrix from IPP/IOP/PixelSpacing")
        .param(ParamDecl::path("path", "",
                               "a DICOM file, a folder (searched recursively) or a DICOMDIR"))
        .param(ParamDecl::string("series", "",
                                 "which series: SeriesInstanceUID, SeriesNumber, or part of the "
                                 "SeriesDescription; empty = the largest image series"))
        .param(
            ParamDecl::integer("slice", -1,
                               "-1: all slices (every phase must have every slice); k >= 0: only "
                               "slice position k (0 = lowest along the normal), giving 2-D + "
                               "time volumes of one slice")
                .range(-1, 100000))
        .param(ParamDecl::boolean("strict", false,
                                  "corrupt or truncated files fail the node (otherwise they are "
                                  "skipped with a warning)"));
  }

  void configure(const Params& p) override {
    path_ = p.get_path("path");
    if (path_.empty())
      throw std::invalid_argument(
          "io.DicomSeries: param 'path': expected a DICOM file, folder or "
          "DICOMDIR, found an empty path");
    series_ = p.get_string("series");
    slice_ = static_cast<int>(p.get_int("slice"));
    strict_ = p.get_bool("strict");
    volumes_.clear();
    loaded_ = false;
    next_ = 0;
  }

  bool generate(Context& ctx) override {
    if (!loaded_) {
      load(ctx);
      loaded_ = true;
    }
    if (next_ >= volumes_.size() || ctx.stop_requested()) return false;
    const int n = static_cast<int>(volumes_.size());
    EmitMeta meta;
    meta.seq = next_;
    meta.timestamp_ns = ctx.now_ns();
    meta.set = SetInfo{std::hash<std::string>{}(ctx.node_id() + "|" + path_.string()),
                       static_cast<std::int32_t>(next_), n};
    ctx.emit("volume", std::shared_ptr<const Volume>(std::move(volumes_[next_])), meta);
    ++next_;
    ctx.progress(double(next_) / n);
    return next_ < volumes_.size();
  }

 private:
  void load(Context& ctx) {
    DicomScanOptions so;
    so.strict = strict_;
    const DicomScan scan = scan_dicom(path_, so);
    for (const auto& w : scan.warnings) ctx.warn(w);
    if (scan.non_image > 0)
      ctx.info(std::to_string(scan.non_image) + " non-image DICOM objects skipped");
    const auto all = assemble_series(scan.frames);
    if (all.empty())
      throw std::runtime_error("io.DicomSeries: " + path_.string() + " holds no image series (" +
                               std::to_string(scan.files.size()) + " files, " +
                               std::to_string(scan.non_image) + " non-image objects, " +
                               std::to_string(scan.unreadable) + " unreadable)");
    const AssembledSeries& s = select_series(all, series_);
    if (all.size() > 1 && series_.empty())
      ctx.info("found " + std::to_string(all.size()) + " series; using the largest, #" +
               std::to_string(s.series_number) + " '" + s.series_description + "' (" +
               std::to_string(s.frames.size()) + " images); set `series` to choose");
    for (const auto& w : s.warnings) ctx.warn(w);
    ctx.info("phases from " + s.phase_source + ": " + std::to_string(s.phase_count()) +
             " phases x " + std::to_string(s.slice_count()) + " slices");
    LoadOptions lo;
    lo.slice = slice_;
    std::vector<std::string> warnings;
    auto vols = load_volumes(s, lo, &warnings);
    for (const auto& w : warnings) ctx.warn(w);
    volumes_.reserve(vols.size());
    for (auto& v : vols) volumes_.push_back(std::make_unique<Volume>(std::move(v)));
  }

  std::filesystem::path path_;
  std::string series_;
  int slice_ = -1;
  bool strict_ = false;
  bool loaded_ = false;
  std::vector<std::unique_ptr<Volume>> volumes_;
  std::size_t next_ = 0;
};
CATHFLOW_REGISTER_NODE(DicomSeries);

}  // namespace
}  // namespace cathflow::io
