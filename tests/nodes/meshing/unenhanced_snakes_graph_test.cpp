// tests/nodes/meshing/unenhanced_snakes_graph_test.cpp — runs graphs/unenhanced_snakes.json
// headless through the CLI (unenhanced phantom -> snakes -> contour filter -> serial-section
// surface -> metrics -> mesh series) and checks what it wrote: 20 closed, 2-manifold, oriented,
// self-intersection-free meshes (CGAL PMP, in the metrics report), one component each, trigger
// times, volumes and the ejection fraction against truth.json.
// The goals, asserted: every volume within 5 % of the truth, EF within 3 points. The
// ends of the stack are 8 mm slabs the blood pool only partly fills; the snakes carry each end
// slab's fill fraction and the partial volume beyond it, and the surface's end caps are placed
// from them (end_caps partial_volume). Before that (fixed 3 mm caps) the worst phase was 8.3 %
// off (the base slab kept or dropped whole) and EF 54.7 % vs 57.7 %; the per-phase figures are
// printed.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "core/phantom/phantom_model.hpp"
#include "nodes/io/mesh_files.hpp"
#include "nodes/meshing/mesh_analysis.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using json = nlohmann::ordered_json;

TEST_CASE("graphs/unenhanced_snakes.json on the unenhanced phantom", "[meshing][graphs]") {
  const auto out = test::temp_dir("graph_unenhanced_snakes");
  const auto r = test::cathflow_cli(
      "run " + test::shell_quote((test::source_dir() / "graphs/unenhanced_snakes.json").string()) +
      " --out " + test::shell_quote(out.string()));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const json truth = json::parse(test::read_text(out / "truth.json"));
  const phantom::HeartModel model = phantom::HeartModel::from_truth(truth);
  const MeshSeries series = io::read_mesh_series(out / "meshes");
  REQUIRE(series.phases.size() == 20);
  REQUIRE(model.phase_count() == 20);
  double vmax = 0, vmin = 1e300, tmax = 0, tmin = 1e300, worst = 0;
  int manifold = 0, clean = 0;
  for (std::size_t p = 0; p < series.phases.size(); ++p) {
    const Mesh& m = *series.phases[p];
    INFO("phase " << p);
    const meshing::Topology t = meshing::analyse_topology(m);
    CHECK(t.closed());
    CHECK(t.manifold());
    CHECK(t.oriented());
    if (t.manifold()) ++manifold;
    CHECK(t.components == 1);
    CHECK(series.trigger_times_ms[p] == Approx(model.trigger_time_ms(int(p))));
    const double v = enclosed_volume_mm3(m) / 1000.0, tv = model.lv_volume_ml(int(p));
    INFO("volume " << v << " ml, truth " << tv << " ml");
    std::printf("  phase %2zu: volume %7.2f ml, truth %7.2f ml, error %+6.2f %%\n", p, v, tv,
                100 * (v / tv - 1));
    CHECK(std::abs(v / tv - 1) <= 0.05);
    worst = std::max(worst, std::abs(v / tv - 1));
    vmax = std::max(vmax, v), vmin = std::min(vmin, v);
    tmax = std::max(tmax, tv), tmin = std::min(tmin, tv);
  }
  const double ef = 100 * (vmax - vmin) / vmax, tef = 100 * (tmax - tmin) / tmax;
  const json rep = json::parse(test::read_text(out / "metrics.json"));
  REQUIRE(rep["phases"].size() == 20);
  for (const auto& ph : rep["phases"]) {
    CHECK(ph["closed"] == true);
    CHECK(ph["manifold"] == true);
    CHECK(ph["self_intersecting"] == false);
    if (ph["manifold"] == true && ph["self_intersecting"] == false) ++clean;
  }
  std::printf(
      "graphs/unenhanced_snakes.json: %d of 20 meshes manifold (%d also free of "
      "self-intersection), worst volume error %.2f %%, EF %.2f %% vs truth %.2f %%\n",
      manifold, clean, 100 * worst, ef, tef);
  CHECK(manifold == 20);
  CHECK(clean == 20);
  CHECK(std::abs(ef - tef) <= 3.0);
}
