// report.PlanReport — the report of a planning run (graphs/plan.json): LV cavity volume per
// phase, ED, ES and EF from the data, the phase meshes and their checks, the segmentation's
// summary and localisation picture, and sanity-check warnings; the phantom's truth only when
// there is one. Writes report.json and report.html into --out when the run ends (see
// plan_report.hpp for what they hold).
//
// Every input is optional and `latest`: the node fires on each arrival and keeps what it has
// seen (it tells a new message by its payload); label volumes and metrics are kept per phase.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <stdexcept>

#include "core/graph/node.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/volume.hpp"
#include "nodes/report/plan_report.hpp"

namespace cathflow {
namespace {

class PlanReport final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("report.PlanReport",
                    "Writes the planning report when the run ends: report.json and report.html "
                    "in --out. The LV cavity volume of each phase is its label voxel count x the "
                    "voxel volume (summation of discs); ED is the largest cavity, ES the "
                    "smallest, EF = (EDV - ESV) / EDV (a single phase has no EF). Sanity checks "
                    "become warnings (node warnings, report.json `warnings`, the HTML): a cavity "
                    "outside 20-500 ml, a slice area that jumps by more than 50 % between "
                    "neighbouring slices or phases (areas below 5 % of the largest slice area, "
                    "the ends of the cavity, are left out), a cavity touching the image border, "
                    "a mesh that is not a closed oriented 2-manifold, and the segmentation's own "
                    "warnings. The header names the patient exactly as the DICOM does. Truth "
                    "columns appear only with a truth (the phantom's truth.json).")
        .optional_input("labels", "LabelVolume",
                        "the LV cavity of each phase (label > 0); kept per phase index")
        .optional_input("series", "MeshSeries",
                        "the phase meshes: triangles and checks (closed, manifold, oriented, "
                        "volume) per phase")
        .optional_input("metrics", "String",
                        "per-phase meshing.MeshMetrics JSON (self-intersection, angles); kept "
                        "per phase")
        .optional_input("segmentation", "String",
                        "the segmentation's JSON summary (seed, basal slice, ..., `warnings`): "
                        "shown as a table, its warnings merged")
        .optional_input("localisation", "Image2D",
                        "the LV seed drawn on the mid slice (embedded, and written as "
                        "report_files/localisation.png)")
        .param(ParamDecl::path("truth", "",
                               "the phantom's truth.json: truth columns beside the volumes and "
                               "EF; empty = none (see truth_from_out)"))
        .param(ParamDecl::boolean(
            "truth_from_out", true,
            "when `truth` is empty: use truth.json in --out (where io.Phantom / io.CineMri "
            "write it) if the images are the phantom's; patient images never get one"))
        .param(ParamDecl::real("min_volume", 20, "smallest plausible LV cavity (warning below)")
                   .range(0, 1e6)
                   .with_unit("ml"))
        .param(ParamDecl::real("max_volume", 500, "largest plausible LV cavity (warning above)")
                   .range(0, 1e6)
                   .with_unit("ml"))
        .param(ParamDecl::real("max_area_jump", 50,
                               "warn when a slice area changes by more than this between "
                               "neighbouring slices or phases (larger / smaller - 1)")
                   .range(0, 1e6)
                   .with_unit("%"))
        .param(ParamDecl::real("min_area_fraction", 5,
                               "slice areas below this fraction of the largest slice area (the "
                               "cavity's ends) are left out of the area-jump checks; between "
                               "slices, pairs with the cavity's first or last slice are left out "
                               "as well (the apex tapers within one slab)")
                   .range(0, 100)
                   .with_unit("%"));
  }

  void configure(const Params& p) override {
    truth_ = p.get_path("truth");
    truth_from_out_ = p.get_bool("truth_from_out");
    in_.checks.min_volume_ml = p.get_float("min_volume");
    in_.checks.max_volume_ml = p.get_float("max_volume");
    in_.checks.max_area_jump = p.get_float("max_area_jump") / 100.0;
    in_.checks.min_area_fraction = p.get_float("min_area_fraction") / 100.0;
    if (in_.checks.min_volume_ml > in_.checks.max_volume_ml)
      throw std::invalid_argument(
          "param 'min_volume' (" + std::to_string(in_.checks.min_volume_ml) +
          " ml) is above param 'max_volume' (" + std::to_string(in_.checks.max_volume_ml) + " ml)");
    if (!truth_.empty() && !std::filesystem::exists(truth_))
      throw std::invalid_argument("param 'truth': file '" + truth_.string() + "' not found");
  }

  void process(Context& ctx) override {
    const auto& d = ctx.decl();
    if (seen_.size() != d.inputs.size()) seen_.assign(d.inputs.size(), nullptr);
    for (std::size_t i = 0; i < d.inputs.size(); ++i) {
      const Message& m = ctx.input(i);
      if (m.empty() || m.payload == seen_[i]) continue;
      seen_[i] = m.payload;
      take(d.inputs[i].name, m);
    }
  }

  void finish(Context& ctx) override {
    if (ctx.out_dir().empty()) {
      ctx.warn("no --out folder: the report was not written");
      return;
    }
    load_truth(ctx);
    const report::json rep = report::build_plan_report(in_);
    report::write_plan_report(ctx.out_dir(), in_, rep);
    for (const auto& w : rep["warnings"]) ctx.warn(w.get<std::string>());
    std::string summary = "report.html: " + std::to_string(rep["volumes"].size()) + " phase(s)";
    if (!rep["ejection_fraction"].is_null()) {
      char b[160];
      std::snprintf(b, sizeof b, ", EDV %.1f ml (phase %d), ESV %.1f ml (phase %d), EF %.1f %%",
                    rep["ejection_fraction"]["edv_ml"].get<double>(), rep["ed_phase"].get<int>(),
                    rep["ejection_fraction"]["esv_ml"].get<double>(), rep["es_phase"].get<int>(),
                    rep["ejection_fraction"]["ef_percent"].get<double>());
      summary += b;
    } else {
      summary += ", " + rep.value("ef_note", std::string("no EF"));
    }
    ctx.info(summary + ", " + std::to_string(rep["warnings"].size()) + " warning(s)");
  }

 private:
  void take(const std::string& input, const Message& m) {
    if (input == "labels") {
      auto l = m.as<LabelVolume>();
      const int phase =
          m.set.in_set() && l->cine.phase_count <= 1 ? m.set.index : l->cine.phase_index;
      in_.labels[phase] = std::move(l);
    } else if (input == "series") {
      in_.series = m.as<MeshSeries>();
    } else if (input == "metrics") {
      report::json j;
      try {
        j = report::json::parse(*m.as<std::string>());
      } catch (const std::exception& e) {
        throw std::runtime_error("input 'metrics' from node '" + std::string(m.source) +
                                 "': expected a meshing.MeshMetrics JSON object: " + e.what());
      }
      if (!j.is_object() || !j.contains("phase") || !j["phase"].is_number_integer())
        throw std::runtime_error("input 'metrics' from node '" + std::string(m.source) +
                                 "': expected a meshing.MeshMetrics JSON object with 'phase'");
      const int phase = j["phase"].get<int>();
      in_.metrics[phase] = std::move(j);
    } else if (input == "segmentation") {
      try {
        in_.segmentation = report::json::parse(*m.as<std::string>());
      } catch (const std::exception& e) {
        throw std::runtime_error("input 'segmentation' from node '" + std::string(m.source) +
                                 "': expected a JSON object: " + e.what());
      }
      if (!in_.segmentation.is_object())
        throw std::runtime_error("input 'segmentation' from node '" + std::string(m.source) +
                                 "': expected a JSON object, found " + in_.segmentation.dump());
    } else if (input == "localisation") {
      in_.localisation = *m.as<Image2D>();
    }
  }

  void load_truth(Context& ctx) {
    std::filesystem::path path = truth_;
    if (path.empty()) {
      // truth.json in --out counts only for the phantom's own images: patient data never gets
      // phantom numbers, even when an earlier phantom run left a truth.json there.
      const bool phantom =
          !in_.labels.empty() && in_.labels.begin()->second->cine.manufacturer == "cathflow";
      if (!truth_from_out_ || !phantom) return;
      path = ctx.out_dir() / "truth.json";
      if (!std::filesystem::exists(path)) return;
    }
    std::ifstream f(path);
    if (!f) throw std::runtime_error("truth file '" + path.string() + "' cannot be opened");
    try {
      in_.truth = report::json::parse(f);
    } catch (const std::exception& e) {
      throw std::runtime_error("truth file '" + path.string() + "': not valid JSON: " + e.what());
    }
    in_.truth_source = path.string();
  }

  report::PlanInputs in_;
  std::vector<std::shared_ptr<const void>> seen_;
  std::filesystem::path truth_;
  bool truth_from_out_ = true;
};
CATHFLOW_REGISTER_NODE(PlanReport);

}  // namespace
}  // namespace cathflow
