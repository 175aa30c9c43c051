// tests/nodes/meshing/mesh_ops_test.cpp — decimation, topology analysis, metrics (against a
// reference mesh and the phantom's analytic surface) and series collection.
#include <catch2/catch.hpp>
#include <fstream>

#include "core/phantom/phantom_model.hpp"
#include "nodes/meshing/cgal_ops.hpp"
#include "nodes/meshing/marching_cubes.hpp"
#include "nodes/meshing/mesh_analysis.hpp"
#include "shapes_support.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::meshing;

namespace {
Mesh ellipsoid_mc(const test::EllipsoidCase& e) {
  const LabelVolume l = e.labels();
  const std::vector<float> f = label_indicator(l, 0, 0);
  return marching_cubes(f.data(), l.geom, 0.5f);
}
test::EllipsoidCase small_case() {
  test::EllipsoidCase e;
  e.size = {50, 50, 50};
  e.centre = {25.2, 24.9, 25.3};
  e.semi_axes = {15, 12, 18};
  return e;
}
}  // namespace

TEST_CASE("topology analysis finds boundaries, non-manifold edges and vertices, misorientation",
          "[meshing][topology]") {
  Mesh tet;
  tet.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  tet.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  Topology t = analyse_topology(tet);
  CHECK(t.closed());
  CHECK(t.manifold());
  CHECK(t.oriented());
  CHECK(t.components == 1);
  CHECK(enclosed_volume_mm3(tet) == Approx(1.0 / 6));

  Mesh open = tet;
  open.triangles.pop_back();
  CHECK(analyse_topology(open).boundary_edges == 3);

  Mesh flipped = tet;
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  CHECK(analyse_topology(flipped).misoriented_edges == 3);

  // Two tetrahedra sharing one vertex: closed, but that vertex is not manifold.
  Mesh bow = tet;
  bow.vertices.push_back({-1, 0, 0});
  bow.vertices.push_back({0, -1, 0});
  bow.vertices.push_back({0, 0, -1});
  bow.triangles.push_back({0, 4, 5});
  bow.triangles.push_back({0, 6, 4});
  bow.triangles.push_back({0, 5, 6});
  bow.triangles.push_back({4, 6, 5});
  t = analyse_topology(bow);
  CHECK(t.closed());
  CHECK(t.nonmanifold_vertices == 1);
  CHECK(t.components == 2);
}

TEST_CASE("decimate: Garland-Heckbert to a count keeps the mesh closed and close",
          "[meshing][decimate]") {
  const test::EllipsoidCase e = small_case();
  const Mesh mc = ellipsoid_mc(e);
  const Mesh d = decimate(mc, mc.triangles.size() / 10);
  CHECK(d.triangles.size() <= mc.triangles.size() / 10);
  CHECK(d.triangles.size() >= mc.triangles.size() / 10 - 4);
  const Topology t = analyse_topology(d);
  CHECK(t.closed());
  CHECK(t.oriented());
  const auto dd =
      distance_to_function(sample_surface(d, 1.0), [&](const Vec3& p) { return e.distance(p); });
  CHECK(dd.mean < 0.4);
  CHECK(enclosed_volume_mm3(d) == Approx(e.volume_mm3()).epsilon(0.02));

  Mesh broken = mc;
  broken.triangles.push_back(broken.triangles.front());  // an edge used three times
  REQUIRE_THROWS_WITH(decimate(broken, 100), Catch::Contains("manifold"));

  auto rig = test::make_node("meshing.Decimate", {{"target", "ratio"}, {"ratio", 0.2}});
  rig.ctx->set<Mesh>("mesh", std::make_shared<const Mesh>(mc));
  rig.fire();
  const auto out = rig.ctx->out<Mesh>("mesh");
  REQUIRE(out.size() == 1);
  CHECK(double(out[0]->triangles.size()) == Approx(0.2 * mc.triangles.size()).epsilon(0.01));
}

TEST_CASE("distances to a reference mesh and self-intersection", "[meshing][metrics]") {
  const test::EllipsoidCase e = small_case();
  const Mesh mc = ellipsoid_mc(e);
  Mesh shifted = mc;
  for (auto& v : shifted.vertices) v.x += 0.5;
  const auto s = sample_surface(mc, 1.0);
  const auto d = summarise(distances_to_mesh(s.points, mc), s.weights);
  CHECK(d.max < 1e-6);
  const auto ds = summarise(distances_to_mesh(s.points, shifted), s.weights);
  CHECK(ds.max <= 0.5 + 1e-9);
  CHECK(ds.mean > 0.05);
  CHECK(approximate_hausdorff(mc, shifted, 1.0) == Approx(0.5).margin(0.1));
  CHECK_FALSE(self_intersects(mc));
  Mesh two = mc;
  for (const auto& t : shifted.triangles)
    two.triangles.push_back({t[0] + std::uint32_t(mc.vertices.size()),
                             t[1] + std::uint32_t(mc.vertices.size()),
                             t[2] + std::uint32_t(mc.vertices.size())});
  two.vertices.insert(two.vertices.end(), shifted.vertices.begin(), shifted.vertices.end());
  CHECK(self_intersects(two));
}

TEST_CASE("meshing.MeshMetrics: truth.json distances and volumes, report in --out",
          "[meshing][metrics][node]") {
  phantom::PhantomOptions po;
  po.phases = 4;
  po.matrix = 96;
  po.slices = 14;
  po.spacing = {1.5, 1.5, 6};
  const phantom::HeartModel model(po);
  const auto dir = test::temp_dir("mesh_metrics_truth");
  {
    std::ofstream f(dir / "truth.json");
    f << model.truth().dump(2);
  }
  // The phantom's LV blood pool at phase 2, rasterised from the model itself.
  auto l = std::make_shared<LabelVolume>();
  l->geom = model.geometry();
  l->labels.resize(l->geom.voxel_count());
  for (int k = 0; k < l->geom.size[2]; ++k)
    for (int j = 0; j < l->geom.size[1]; ++j)
      for (int i = 0; i < l->geom.size[0]; ++i)
        l->labels[l->geom.index(i, j, k)] =
            model.in_lv_blood(2, l->geom.to_patient({double(i), double(j), double(k)}));
  l->cine.phase_index = 2;
  l->cine.phase_count = 4;
  const std::vector<float> f = label_indicator(*l, 0, 0);
  auto mesh = std::make_shared<Mesh>(marching_cubes(f.data(), l->geom, 0.5f));
  mesh->phase_index = 2;
  mesh->phase_count = 4;

  auto rig = test::make_node("meshing.MeshMetrics", {{"truth_from_out", true}});
  rig.ctx->out_dir_ = dir;
  rig.ctx->set<Mesh>("mesh", std::shared_ptr<const Mesh>(mesh));
  rig.fire();
  REQUIRE(rig.ctx->out<Mesh>("mesh").size() == 1);
  const auto metrics = rig.ctx->out<std::string>("metrics");
  REQUIRE(metrics.size() == 1);
  const json j = json::parse(*metrics[0]);
  CHECK(j["closed"] == true);
  CHECK(j["manifold"] == true);
  CHECK(j["self_intersecting"] == false);
  CHECK(j["components"] == 1);
  CHECK(j["truth"]["volume_ml"].get<double>() == Approx(model.lv_volume_ml(2)));
  CHECK(std::abs(j["truth"]["volume_error_percent"].get<double>()) < 8);
  CHECK(j["truth"]["mean_mm"].get<double>() < 1.5);
  rig.node->finish(*rig.ctx);
  const json rep = json::parse(test::read_text(dir / "metrics.json"));
  CHECK(rep["format"] == "cathflow-mesh-metrics");
  CHECK(rep["phases"].size() == 1);
  CHECK(rep["summary"]["truth_ef_percent"].get<double>() > 40);

  // Patient data: no truth.json in --out (or no --out) is no error, just no truth figures.
  for (bool with_out : {true, false}) {
    auto missing = test::make_node("meshing.MeshMetrics", {{"truth_from_out", true}});
    const auto none = test::temp_dir("mesh_metrics_no_truth");
    if (with_out) missing.ctx->out_dir_ = none;
    missing.ctx->set<Mesh>("mesh", std::shared_ptr<const Mesh>(mesh));
    REQUIRE_NOTHROW(missing.fire());
    const auto m2 = missing.ctx->out<std::string>("metrics");
    REQUIRE(m2.size() == 1);
    const json j2 = json::parse(*m2[0]);
    CHECK(!j2.contains("truth"));
    CHECK(j2["volume_ml"].get<double>() == Approx(j["volume_ml"].get<double>()));
    missing.node->finish(*missing.ctx);
    if (with_out) {
      const json r2 = json::parse(test::read_text(none / "metrics.json"));
      CHECK(!r2["summary"].contains("truth_ef_percent"));
      CHECK(r2["summary"].contains("edv_ml"));
    }
  }
  // A truth.json in --out that does not fit the meshes (another run's): a warning, no figures.
  {
    auto stale = test::make_node("meshing.MeshMetrics", {{"truth_from_out", true}});
    stale.ctx->out_dir_ = dir;
    Mesh other = *mesh;
    other.phase_count = 7;
    stale.ctx->set<Mesh>("mesh", std::make_shared<const Mesh>(other));
    REQUIRE_NOTHROW(stale.fire());
    const json j3 = json::parse(*stale.ctx->out<std::string>("metrics").at(0));
    CHECK(!j3.contains("truth"));
    std::string warned;
    for (const auto& w : stale.ctx->warnings) warned += w;
    CHECK_THAT(warned, Catch::Contains("not these images' truth"));
  }
  // A truth file named explicitly must exist.
  REQUIRE_THROWS_WITH(
      test::make_node("meshing.MeshMetrics", {{"truth", (dir / "absent.json").string()}}),
      Catch::Contains("absent.json") && Catch::Contains("cannot be opened"));
  auto strict = test::make_node("meshing.MeshMetrics", {{"require_closed", true}});
  Mesh open = *mesh;
  open.triangles.pop_back();
  strict.ctx->set<Mesh>("mesh", std::make_shared<const Mesh>(open));
  REQUIRE_THROWS_WITH(strict.fire(),
                      Catch::Contains("NOT closed") && Catch::Contains("boundary edges 3"));
}

TEST_CASE("meshing.CollectSeries orders phases and checks the set", "[meshing][series]") {
  auto rig = test::make_node("meshing.CollectSeries");
  std::vector<Message> set;
  for (int p : {2, 0, 1}) {
    auto m = std::make_shared<Mesh>();
    m->vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    m->triangles = {{0, 1, 2}};
    m->phase_index = p;
    m->phase_count = 3;
    m->trigger_time_ms = 100.0 * p;
    m->nominal_interval_ms = 857;
    Message msg = make_message<Mesh>(std::shared_ptr<const Mesh>(m));
    msg.set = SetInfo{1, p, 3};
    set.push_back(msg);
  }
  rig.ctx->set_collection("meshes", set);
  rig.fire();
  const auto s = rig.ctx->out<MeshSeries>("series");
  REQUIRE(s.size() == 1);
  REQUIRE(s[0]->phases.size() == 3);
  CHECK(s[0]->phases[0]->phase_index == 0);
  CHECK(s[0]->phases[2]->phase_index == 2);
  CHECK(s[0]->trigger_times_ms == std::vector<double>{0, 100, 200});
  CHECK(s[0]->nominal_interval_ms == 857);

  set.push_back(set[0]);
  rig.ctx->set_collection("meshes", set);
  REQUIRE_THROWS_WITH(rig.fire(), Catch::Contains("two meshes of phase 2"));
}
