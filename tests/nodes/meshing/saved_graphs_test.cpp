// tests/nodes/meshing/saved_graphs_test.cpp — runs graphs/contrast_enhanced.json and
// graphs/mc_baseline.json headless through the CLI on the enhanced phantom and checks what they
// wrote: 20 meshes, each closed and manifold, LV volumes within 5 % of truth.json, ejection
// fraction within 3 percentage points, and the metrics report beside them (contrast_enhanced: mean
// error <= 0.5 mm and max <= 3 mm against the analytic surface in every phase).
#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>

#include "core/phantom/phantom_model.hpp"
#include "nodes/io/mesh_files.hpp"
#include "nodes/meshing/mesh_analysis.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using json = nlohmann::ordered_json;

namespace {
void check_graph_outputs(const std::string& graph, double max_mean_error_mm,
                         double max_max_error_mm) {
  const auto out = test::temp_dir("graph_" + graph);
  const auto r = test::cathflow_cli(
      "run " + test::shell_quote((test::source_dir() / "graphs" / (graph + ".json")).string()) +
      " --out " + test::shell_quote(out.string()));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const json truth = json::parse(test::read_text(out / "truth.json"));
  const phantom::HeartModel model = phantom::HeartModel::from_truth(truth);
  const MeshSeries series = io::read_mesh_series(out / "meshes");
  REQUIRE(series.phases.size() == 20);
  REQUIRE(model.phase_count() == 20);
  double vmax = 0, vmin = 1e300, tmax = 0, tmin = 1e300;
  for (std::size_t p = 0; p < series.phases.size(); ++p) {
    const Mesh& m = *series.phases[p];
    INFO(graph << " phase " << p);
    const meshing::Topology t = meshing::analyse_topology(m);
    CHECK(t.closed());
    CHECK(t.manifold());
    CHECK(t.oriented());
    CHECK(t.components == 1);
    CHECK(series.trigger_times_ms[p] == Approx(model.trigger_time_ms(int(p))));
    const double v = enclosed_volume_mm3(m) / 1000.0, tv = model.lv_volume_ml(int(p));
    CHECK(std::abs(v / tv - 1) <= 0.05);
    vmax = std::max(vmax, v), vmin = std::min(vmin, v);
    tmax = std::max(tmax, tv), tmin = std::min(tmin, tv);
  }
  const double ef = 100 * (vmax - vmin) / vmax, tef = 100 * (tmax - tmin) / tmax;
  INFO(graph << ": EF " << ef << " % vs truth " << tef << " %");
  CHECK(std::abs(ef - tef) <= 3.0);
  const json rep = json::parse(test::read_text(out / "metrics.json"));
  REQUIRE(rep["phases"].size() == 20);
  for (const auto& ph : rep["phases"]) {
    CHECK(ph["self_intersecting"] == false);
    CHECK(ph["truth"]["mean_mm"].get<double>() <= max_mean_error_mm);
    CHECK(ph["truth"]["max_mm"].get<double>() <= max_max_error_mm);
  }
}
}  // namespace

TEST_CASE("graphs/contrast_enhanced.json on the enhanced phantom", "[meshing][graphs]") {
  // The goal at 1.5 x 1.5 x 8 mm: mean error <= 0.5 mm, max <= 3 mm (every phase here).
  check_graph_outputs("contrast_enhanced", 0.5, 3.0);
}

TEST_CASE("graphs/mc_baseline.json on the enhanced phantom", "[meshing][graphs]") {
  check_graph_outputs("mc_baseline", 0.8, 1e9);
}
