// report.ProcedureReport — gathers what a procedure run measured (per-phase mesh metrics of each
// mesh path, R-peaks and their truth, registration error, cardiac phase per frame and its truth,
// figures, overlay key frames) and, when the run ends, writes report.json, report.html and PNG
// plots into the run's --out folder, with each node's time from the executor.
//
// Every input is optional and `latest`: the node fires on each arrival and keeps what it has
// seen (it tells a new message by its payload), so any subset of a procedure graph can feed it.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>

#include "core/graph/node.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "core/types/signals.hpp"
#include "core/types/volume.hpp"
#include "nodes/report/procedure_report.hpp"

namespace cathflow {
namespace {

class ProcedureReport final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("report.ProcedureReport",
                    "Writes the procedure report when the run ends: report.json (the figures as "
                    "data, with each goal and whether it is met), report.html (tables, the "
                    "volume-curve and surface plots, figures and overlay key frames, embedded as "
                    "PNG) and report_files/*.png, in the run's --out folder. Volumes and errors "
                    "are judged against the phantom's truth.json in that folder.")
        .optional_input("delaunay_metrics", "String",
                        "per-phase meshing.MeshMetrics JSON of the adaptive Delaunay path")
        .optional_input("mc_metrics", "String",
                        "per-phase meshing.MeshMetrics JSON of marching cubes (full detail: the "
                        "triangle budget the Delaunay path is compared with)")
        .optional_input("mc_decimated_metrics", "String",
                        "per-phase meshing.MeshMetrics JSON of marching cubes + decimation")
        .optional_input("serial_metrics", "String",
                        "per-phase meshing.MeshMetrics JSON of the snakes + serial-section path")
        .optional_input("rpeaks", "RPeak", "R-peaks detected on the ECG")
        .optional_input("rpeaks_truth", "RPeak", "the true R-peaks (devices.EcgSynthetic truth)")
        .optional_input("registration_rms_mm", "Float",
                        "fiducial reprojection error after correction, mm at the isocentre")
        .optional_input("registration_rms_px", "Float",
                        "fiducial reprojection error after correction, pixels")
        .optional_input("registration_correction", "Transform",
                        "the rigid correction the fiducials asked for (translation and rotation "
                        "are reported)")
        .optional_input("phase", "CardiacPhase", "the cardiac phase computed for each X-ray frame")
        .optional_input("true_phase", "CardiacPhase",
                        "the true cardiac phase of each frame (devices.XraySynthetic)")
        .optional_input("figure_1", "Image2D",
                        "a figure to embed (the last image received is kept), named after the "
                        "node that made it and captioned from `captions`")
        .optional_input("figure_2", "Image2D", "a second figure (as figure_1)")
        .optional_input("figure_3", "Image2D", "a third figure (as figure_1)")
        .optional_input("figure_4", "Image2D", "a fourth figure (as figure_1)")
        .optional_input("overlay", "Image2D", "overlay frames; key frames are kept (`keyframes`)")
        .optional_input("cine", "Volume",
                        "the cine MRI (any phase): the header names the patient (name, id, study "
                        "date, series description) exactly as the DICOM has them")
        .optional_input("overlay_series", "MeshSeries",
                        "the mesh series the overlay got (meshing.SelectSeries' output): the "
                        "report names the path whose meshes these are, whatever overlay_path says")
        .optional_input("ecg", "EcgSamples",
                        "the ECG the R-peaks were detected on: its start is drawn as a strip with "
                        "the R-peaks (`ecg_strip_s`)")
        .param(ParamDecl::choice("overlay_path", "delaunay",
                                 {"delaunay", "marching_cubes", "serial_sections"},
                                 "which mesh path feeds the overlay (stated in the report when "
                                 "input overlay_series is not linked)"))
        .param(ParamDecl::real("ecg_strip_s", 10, "seconds of ECG drawn in the report")
                   .range(0.5, 600)
                   .with_unit("s"))
        .param(ParamDecl::string("overlay_node", "overlay",
                                 "id of the render.Overlay node whose timing the report shows"))
        .param(ParamDecl::string("captions", "",
                                 "figure captions as 'node_id: caption' lines separated by "
                                 "'|' (a figure without one is captioned with its node id)"))
        .param(ParamDecl::integer("keyframes", 4, "overlay key frames to embed").range(0, 32))
        .param(ParamDecl::integer("keyframe_every", 60, "keep every Nth overlay frame")
                   .range(1, 100000)
                   .with_unit("frames"))
        .param(ParamDecl::real("rpeak_learning_s", 2.5,
                               "R-peak decision latency is summarised over beats from this long "
                               "after the first true beat (the detector learns before)")
                   .range(0, 3600)
                   .with_unit("s"))
        .param(ParamDecl::real("rpeak_window_ms", 150,
                               "a detected R-peak matches a true one within this window")
                   .range(1, 1000)
                   .with_unit("ms"))
        .param(ParamDecl::path("truth", "",
                               "the phantom's truth.json; empty = truth.json in the --out folder "
                               "(where io.Phantom writes it), none if absent"));
  }

  void configure(const Params& p) override {
    in_.overlay_path = p.get_enum("overlay_path");
    in_.overlay_node = p.get_string("overlay_node");
    keyframes_ = static_cast<int>(p.get_int("keyframes"));
    keyframe_every_ = p.get_int("keyframe_every");
    in_.rpeak_match_window_s = p.get_float("rpeak_window_ms") / 1e3;
    in_.rpeak_learning_s = p.get_float("rpeak_learning_s");
    truth_ = p.get_path("truth");
    ecg_strip_s_ = p.get_float("ecg_strip_s");
    std::stringstream ss(p.get_string("captions"));
    std::string item;
    while (std::getline(ss, item, '|')) {
      const auto colon = item.find(':');
      if (colon == std::string::npos) {
        if (item.find_first_not_of(" \t") == std::string::npos) continue;
        throw std::invalid_argument("param 'captions': expected 'node_id: caption', found '" +
                                    item + "'");
      }
      captions_[trim(item.substr(0, colon))] = trim(item.substr(colon + 1));
    }
    in_.paths = {{"delaunay", "adaptive Delaunay", {}},
                 {"marching_cubes", "marching cubes", {}},
                 {"mc_decimated", "marching cubes + decimation", {}},
                 {"serial_sections", "snakes + serial sections", {}}};
  }

  void process(Context& ctx) override {
    const auto& d = ctx.decl();
    if (seen_.size() != d.inputs.size()) seen_.assign(d.inputs.size(), nullptr);
    for (std::size_t i = 0; i < d.inputs.size(); ++i) {
      const Message& m = ctx.input(i);
      if (m.empty() || m.payload == seen_[i]) continue;
      seen_[i] = m.payload;
      take(ctx, d.inputs[i].name, m);
    }
  }

  void finish(Context& ctx) override {
    if (ctx.out_dir().empty()) {
      ctx.warn("no --out folder: the report was not written");
      return;
    }
    const auto truth_path = truth_.empty() ? ctx.out_dir() / "truth.json" : truth_;
    if (std::filesystem::exists(truth_path)) {
      std::ifstream f(truth_path);
      try {
        in_.truth = report::json::parse(f);
      } catch (const std::exception& e) {
        throw std::runtime_error("truth file '" + truth_path.string() +
                                 "': not valid JSON: " + e.what());
      }
    } else if (!truth_.empty()) {
      throw std::runtime_error("param 'truth': file '" + truth_path.string() + "' not found");
    }
    in_.run_summary = ctx.run_summary();
    std::vector<report::Figure> figs;
    for (auto& [input, f] : figures_) figs.push_back(f);
    figs.insert(figs.end(), keyframes_taken_.begin(), keyframes_taken_.end());
    in_.figures = std::move(figs);
    const auto rep = report::build_report(in_);
    report::write_report(ctx.out_dir(), in_, rep);
    std::size_t met = 0;
    for (const auto& g : rep["goals"]) met += g["pass"].get<bool>() ? 1 : 0;
    const std::string summary = "report.html: " + std::to_string(met) + " of " +
                                std::to_string(rep["goals"].size()) + " goals met";
    if (met == rep["goals"].size())
      ctx.info(summary);
    else
      ctx.warn(summary);
  }

 private:
  static std::string trim(const std::string& s) {
    const auto a = s.find_first_not_of(" \t\n");
    const auto b = s.find_last_not_of(" \t\n");
    return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
  }

  void take(Context& ctx, const std::string& input, const Message& m) {
    if (input == "delaunay_metrics" || input == "mc_metrics" || input == "mc_decimated_metrics" ||
        input == "serial_metrics") {
      const std::size_t k = input == "delaunay_metrics"       ? 0
                            : input == "mc_metrics"           ? 1
                            : input == "mc_decimated_metrics" ? 2
                                                              : 3;
      report::json j;
      try {
        j = report::json::parse(*m.as<std::string>());
      } catch (const std::exception& e) {
        throw std::runtime_error("input '" + input + "' from node '" + std::string(m.source) +
                                 "': expected a meshing.MeshMetrics JSON object: " + e.what());
      }
      if (!j.is_object() || !j.contains("phase") || !j.contains("volume_ml"))
        throw std::runtime_error("input '" + input + "' from node '" + std::string(m.source) +
                                 "': expected a meshing.MeshMetrics JSON object with 'phase' and "
                                 "'volume_ml'");
      const int phase = j["phase"].get<int>();
      in_.paths[k].phases[phase] = std::move(j);
    } else if (input == "registration_correction") {
      const auto t = m.as<Transform>();
      const Mat4& a = t->matrix;
      in_.correction_mm = std::sqrt(a(0, 3) * a(0, 3) + a(1, 3) * a(1, 3) + a(2, 3) * a(2, 3));
      const double c = std::clamp((a(0, 0) + a(1, 1) + a(2, 2) - 1.0) / 2.0, -1.0, 1.0);
      in_.correction_deg = std::acos(c) * 180.0 / M_PI;
    } else if (input == "rpeaks") {
      in_.rpeaks.push_back(*m.as<RPeak>());
    } else if (input == "rpeaks_truth") {
      in_.rpeaks_truth.push_back(*m.as<RPeak>());
    } else if (input == "registration_rms_mm") {
      in_.registration_rms_mm = *m.as<double>();
    } else if (input == "registration_rms_px") {
      in_.registration_rms_px = *m.as<double>();
    } else if (input == "phase") {
      const auto p = m.as<CardiacPhase>();
      in_.phase_computed[p->frame_time_ns ? p->frame_time_ns : m.timestamp_ns] = *p;
    } else if (input == "true_phase") {
      const auto p = m.as<CardiacPhase>();
      in_.phase_true[p->frame_time_ns ? p->frame_time_ns : m.timestamp_ns] = *p;
    } else if (input.rfind("figure_", 0) == 0) {
      const std::string id = m.source.empty() ? input : std::string(m.source);
      const auto cap = captions_.find(id);
      report::Figure f;
      f.id = id;
      f.caption = cap != captions_.end() ? cap->second : id;
      f.image = *m.as<Image2D>();
      figures_[input] = std::move(f);  // the last image of each figure input
    } else if (input == "cine") {
      const CineInfo& c = m.as<Volume>()->cine;
      const bool phantom = c.manufacturer == "cathflow";
      in_.patient = report::json{{"source", phantom ? "phantom" : "DICOM"},
                                 {"name", c.patient_name},
                                 {"id", c.patient_id},
                                 {"study_date", c.study_date},
                                 {"study_description", c.study_description},
                                 {"series_description", c.series_description}};
    } else if (input == "overlay_series") {
      in_.overlay_triangles.clear();
      for (const auto& mesh : m.as<MeshSeries>()->phases)
        in_.overlay_triangles.push_back(mesh ? mesh->triangles.size() : 0);
    } else if (input == "ecg") {
      const auto e = m.as<EcgSamples>();
      if (e->samples.empty() || e->samples[0].empty() || !(e->sample_rate_hz > 0)) return;
      if (in_.ecg_lead.empty()) in_.ecg_lead = e->leads.empty() ? "lead 1" : e->leads[0];
      const auto limit = static_cast<std::size_t>(ecg_strip_s_ * e->sample_rate_hz);
      for (std::size_t i = 0; i < e->samples[0].size() && in_.ecg_mv.size() < limit; ++i) {
        in_.ecg_time_ns.push_back(
            e->t0_ns + static_cast<std::int64_t>(static_cast<double>(i) * 1e9 / e->sample_rate_hz));
        in_.ecg_mv.push_back(e->samples[0][i]);
      }
    } else if (input == "overlay") {
      const std::int64_t k = overlay_count_++;
      if (k % keyframe_every_ == 0 && kept_keyframes_ < keyframes_) {
        ++kept_keyframes_;
        report::Figure f;
        f.id = "overlay_keyframe_" + std::to_string(kept_keyframes_);
        f.caption = "overlay frame " + std::to_string(k) + " at t = " +
                    std::to_string(static_cast<double>(m.timestamp_ns) / 1e9).substr(0, 6) +
                    " s (run clock)";
        f.image = *m.as<Image2D>();
        keyframes_taken_.push_back(std::move(f));
      }
    }
    (void)ctx;
  }

  report::ReportInputs in_;
  std::vector<std::shared_ptr<const void>> seen_;  // the last payload taken, per input
  std::map<std::string, std::string> captions_;
  std::map<std::string, report::Figure> figures_;  // by input (figure_1 .. figure_4)
  std::vector<report::Figure> keyframes_taken_;
  std::filesystem::path truth_;
  double ecg_strip_s_ = 10;
  int keyframes_ = 4, kept_keyframes_ = 0;
  std::int64_t keyframe_every_ = 60, overlay_count_ = 0;
};
CATHFLOW_REGISTER_NODE(ProcedureReport);

}  // namespace
}  // namespace cathflow
