// nodes/meshing/mesh_metrics_node.cpp — meshing.MeshMetrics: measures each mesh (counts, area,
// volume, topology, self-intersection, angles) and its distance to a reference — another mesh,
// or the phantom's analytic LV blood-pool surface from truth.json — and passes the mesh on.
// Per-phase figures go to node info, to the `metrics` output, and (at the end of the run) to a
// JSON report in --out with a summary (end-diastolic / end-systolic volumes, ejection fraction).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/graph/node.hpp"
#include "core/phantom/phantom_model.hpp"
#include "core/types/mesh.hpp"
#include "nodes/meshing/cgal_ops.hpp"
#include "nodes/meshing/mesh_analysis.hpp"

namespace cathflow::meshing {
namespace {

json distance_json(const DistanceSummary& d) {
  return json{{"mean_mm", d.mean}, {"rms_mm", d.rms}, {"max_mm", d.max}, {"samples", d.samples}};
}

void write_atomically(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("cannot write '" + tmp.string() + "'");
    f << text;
    if (!f.flush()) throw std::runtime_error("cannot write '" + tmp.string() + "'");
  }
  std::filesystem::rename(tmp, path);
}

class MeshMetrics final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("meshing.MeshMetrics",
                    "Measures each mesh and passes it on: triangle and vertex counts, area, "
                    "enclosed volume (ml), closed / manifold / oriented / self-intersecting "
                    "(CGAL PMP), connected components, triangle angles (minimum, histogram of "
                    "each triangle's smallest angle), and the mean and maximum distance (mm) to "
                    "a reference mesh (CGAL AABB tree; symmetric approximate Hausdorff) or to "
                    "the phantom's analytic LV blood-pool surface (truth.json). At the end of "
                    "the run writes a JSON report to --out with a summary: ED/ES volumes and "
                    "ejection fraction, and the truth's when known.")
        .input("mesh", "Mesh", "mesh of one phase")
        .optional_input("reference", "Mesh",
                        "optional reference mesh to measure distances to (sample-and-hold)",
                        InputPolicy::Latest)
        .output("mesh", "Mesh", "the input mesh, unchanged")
        .output("metrics", "String", "the phase's metrics as a JSON object")
        .param(ParamDecl::path("truth", "",
                               "phantom truth.json for analytic distances and true volumes; "
                               "empty = none (see truth_from_out)"))
        .param(ParamDecl::boolean("truth_from_out", false,
                                  "read truth.json from the run's --out folder, where io.Phantom "
                                  "writes it (used when `truth` is empty); when there is none "
                                  "(patient data, or no --out) the metrics have no truth-based "
                                  "figures"))
        .param(ParamDecl::real("samples_per_mm2", 1.0,
                               "surface sampling density for distances (area-weighted; every "
                               "vertex and triangle centroid is always sampled)")
                   .range(0, 100)
                   .with_unit("1/mm^2"))
        .param(ParamDecl::boolean("check_self_intersection", true,
                                  "run CGAL's self-intersection test (the slowest metric)"))
        .param(ParamDecl::boolean("require_closed", false,
                                  "fail the node when a mesh is not closed, manifold and "
                                  "consistently oriented"))
        .param(ParamDecl::string("report", "metrics.json",
                                 "file name of the JSON report inside --out; empty = none"))
        .parallel();
  }

  void configure(const Params& p) override {
    truth_path_ = p.get_path("truth");
    truth_from_out_ = p.get_bool("truth_from_out");
    per_mm2_ = p.get_float("samples_per_mm2");
    self_x_ = p.get_bool("check_self_intersection");
    require_closed_ = p.get_bool("require_closed");
    report_ = p.get_string("report");
    if (report_.find('/') != std::string::npos || report_ == "." || report_ == "..")
      throw std::invalid_argument("param 'report': expected a plain file name, found '" + report_ +
                                  "'");
    if (!truth_path_.empty()) load_truth(truth_path_);
  }

  void process(Context& ctx) override {
    const auto mesh = ctx.in<Mesh>("mesh");
    const std::string phase =
        "phase " + std::to_string(mesh->phase_index) + " of " + std::to_string(mesh->phase_count);
    if (truth_path_.empty() && truth_from_out_) {
      // No truth.json in --out (patient data) or no --out at all: no truth-based figures.
      std::call_once(truth_once_, [&] {
        if (ctx.out_dir().empty()) {
          ctx.info("no --out folder, so no truth.json: no truth-based figures");
        } else if (!std::filesystem::exists(ctx.out_dir() / "truth.json")) {
          ctx.info("no truth.json in --out (" + ctx.out_dir().string() +
                   "): no truth-based figures");
        } else {
          try {
            load_truth(ctx.out_dir() / "truth.json");
          } catch (...) {
            truth_failed_ = true;
            throw;
          }
        }
      });
      if (truth_failed_)
        throw std::runtime_error("truth.json from --out could not be loaded (see first error)");
    }
    json j;
    j["phase"] = mesh->phase_index;
    j["phase_count"] = mesh->phase_count;
    j["trigger_time_ms"] = mesh->trigger_time_ms;
    j["triangles"] = mesh->triangles.size();
    j["vertices"] = mesh->vertices.size();
    j["area_mm2"] = surface_area_mm2(*mesh);
    const double vol_ml = enclosed_volume_mm3(*mesh) / 1000.0;
    j["volume_ml"] = vol_ml;
    const Topology t = analyse_topology(*mesh);
    j["closed"] = t.closed();
    j["manifold"] = t.manifold();
    j["oriented"] = t.oriented();
    j["boundary_edges"] = t.boundary_edges;
    j["nonmanifold_edges"] = t.nonmanifold_edges;
    j["nonmanifold_vertices"] = t.nonmanifold_vertices;
    j["components"] = t.components;
    if (self_x_) j["self_intersecting"] = self_intersects(*mesh);
    const AngleStats a = angle_stats(*mesh);
    j["min_angle_deg"] = a.min_deg;
    j["mean_min_angle_deg"] = a.mean_min_deg;
    j["triangles_below_25_deg"] = a.below_25;
    j["min_angle_histogram_10deg"] = a.min_angle_histogram;
    std::optional<SurfaceSamples> samples;
    auto get_samples = [&]() -> const SurfaceSamples& {
      if (!samples) samples = sample_surface(*mesh, per_mm2_);
      return *samples;
    };
    if (ctx.has_input("reference")) {
      const auto ref = ctx.in<Mesh>("reference");
      const auto& s = get_samples();
      const DistanceSummary d = summarise(distances_to_mesh(s.points, *ref), s.weights);
      const double per = std::max(per_mm2_, 0.1);
      j["reference"] = distance_json(d);
      j["reference"]["hausdorff_mm"] = std::max(approximate_hausdorff(*mesh, *ref, per),
                                                approximate_hausdorff(*ref, *mesh, per));
    }
    if (model_ && truth_path_.empty() && mesh->phase_count != model_->phase_count()) {
      // A truth.json found in --out that does not fit these meshes (one left there by an earlier
      // phantom run): said once, and no truth figures rather than wrong ones.
      std::call_once(mismatch_once_, [&] {
        ctx.warn("truth.json in --out has " + std::to_string(model_->phase_count()) +
                 " phases but the meshes have " + std::to_string(mesh->phase_count) +
                 ": it is not these images' truth (left by an earlier run?); no truth-based "
                 "figures");
      });
      truth_mismatch_ = true;
    }
    if (model_ && !truth_mismatch_) {
      if (mesh->phase_index < 0 || mesh->phase_index >= model_->phase_count())
        throw std::runtime_error(phase + ": the truth has phases 0.." +
                                 std::to_string(model_->phase_count() - 1));
      const int ph = mesh->phase_index;
      const DistanceSummary d = distance_to_function(
          get_samples(), [&](const Vec3& p) { return model_->lv_blood_surface_distance(ph, p); });
      j["truth"] = distance_json(d);
      const double tv = model_->lv_volume_ml(ph);
      j["truth"]["volume_ml"] = tv;
      j["truth"]["volume_error_percent"] = 100.0 * (vol_ml / tv - 1.0);
    }
    char line[256];
    std::snprintf(
        line, sizeof line, "%s: %zu triangles, %.2f ml, %s, min angle %.1f deg", phase.c_str(),
        mesh->triangles.size(), vol_ml,
        t.closed() && t.manifold() && t.oriented() ? "closed manifold" : "NOT closed/manifold",
        a.min_deg);
    std::string msg = line;
    if (j.contains("truth")) {
      std::snprintf(line, sizeof line, "; truth %.2f ml (%+.2f %%), mean %.3f mm, max %.3f mm",
                    j["truth"]["volume_ml"].get<double>(),
                    j["truth"]["volume_error_percent"].get<double>(),
                    j["truth"]["mean_mm"].get<double>(), j["truth"]["max_mm"].get<double>());
      msg += line;
    }
    if (require_closed_ && !(t.closed() && t.manifold() && t.oriented()))
      throw std::runtime_error(msg + " (boundary edges " + std::to_string(t.boundary_edges) +
                               ", non-manifold edges " + std::to_string(t.nonmanifold_edges) +
                               ", non-manifold vertices " + std::to_string(t.nonmanifold_vertices) +
                               ", misoriented edges " + std::to_string(t.misoriented_edges) + ")");
    ctx.info(msg);
    {
      std::lock_guard lock(mutex_);
      results_[mesh->phase_index] = j;
    }
    ctx.emit<std::string>("metrics", std::make_shared<const std::string>(j.dump()));
    ctx.emit<Mesh>("mesh", mesh);
  }

  void finish(Context& ctx) override {
    if (report_.empty() || ctx.out_dir().empty() || results_.empty()) return;
    json rep;
    rep["format"] = "cathflow-mesh-metrics";
    rep["version"] = 1;
    rep["node"] = ctx.node_id();
    json phases = json::array();
    double vmax = -1, vmin = 1e300;
    for (const auto& [ph, j] : results_) {
      phases.push_back(j);
      vmax = std::max(vmax, j["volume_ml"].get<double>());
      vmin = std::min(vmin, j["volume_ml"].get<double>());
    }
    json sum;
    sum["phases"] = results_.size();
    sum["edv_ml"] = vmax;
    sum["esv_ml"] = vmin;
    sum["ef_percent"] = vmax > 0 ? 100.0 * (vmax - vmin) / vmax : 0.0;
    if (model_ && !truth_mismatch_) {
      double tmax = -1, tmin = 1e300;
      for (int p = 0; p < model_->phase_count(); ++p) {
        tmax = std::max(tmax, model_->lv_volume_ml(p));
        tmin = std::min(tmin, model_->lv_volume_ml(p));
      }
      sum["truth_edv_ml"] = tmax;
      sum["truth_esv_ml"] = tmin;
      sum["truth_ef_percent"] = 100.0 * (tmax - tmin) / tmax;
    }
    rep["summary"] = sum;
    rep["phases"] = phases;
    write_atomically(ctx.out_dir() / report_, rep.dump(2) + "\n");
  }

 private:
  void load_truth(const std::filesystem::path& path) {
    std::ifstream f(path);
    if (!f)
      throw std::runtime_error("truth file '" + path.string() +
                               "' cannot be opened (expected the phantom's truth.json)");
    json j;
    try {
      j = json::parse(f);
      model_ = std::make_unique<phantom::HeartModel>(phantom::HeartModel::from_truth(j));
    } catch (const std::exception& e) {
      throw std::runtime_error("truth file '" + path.string() + "': " + e.what());
    }
  }

  std::filesystem::path truth_path_;
  bool truth_from_out_ = false;
  double per_mm2_ = 1.0;
  bool self_x_ = true;
  bool require_closed_ = false;
  std::string report_ = "metrics.json";
  std::unique_ptr<phantom::HeartModel> model_;
  std::once_flag truth_once_, mismatch_once_;
  std::atomic<bool> truth_failed_{false}, truth_mismatch_{false};
  std::mutex mutex_;
  std::map<int, json> results_;
};
CATHFLOW_REGISTER_NODE(MeshMetrics);

}  // namespace
}  // namespace cathflow::meshing
