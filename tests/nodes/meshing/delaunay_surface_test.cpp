// tests/nodes/meshing/delaunay_surface_test.cpp — CGAL Delaunay surface extraction on analytic
// ellipsoids: closed, manifold, oriented, angles, triangle budget against marching cubes,
// accuracy, determinism for a seed, anisotropic slices, and the node's errors.
#include <catch2/catch.hpp>

#include "nodes/meshing/cgal_ops.hpp"
#include "nodes/meshing/marching_cubes.hpp"
#include "nodes/meshing/mesh_analysis.hpp"
#include "shapes_support.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::meshing;

TEST_CASE("Delaunay surface: 1 mm ellipsoid, few triangles, >= 25 deg, closer than MC",
          "[meshing][delaunay]") {
  test::EllipsoidCase e;
  const LabelVolume l = e.labels();
  FieldOptions fo;
  fo.sigma_mm = 1.0;
  const SurfaceField f = make_surface_field(l, fo);
  DelaunayOptions o;
  o.facet_size_mm = 6;
  o.facet_distance_mm = 0.2;
  const Mesh d = delaunay_surface(f.values, f.geom, f.iso, o);
  const std::vector<float> mask = label_indicator(l, 0, 0);
  const Mesh mc = marching_cubes(mask.data(), l.geom, 0.5f);

  const Topology t = analyse_topology(d);
  REQUIRE(t.closed());
  REQUIRE(t.manifold());
  REQUIRE(t.oriented());
  REQUIRE(t.components == 1);
  REQUIRE_FALSE(self_intersects(d));
  CHECK(angle_stats(d).min_deg >= 25);
  CHECK(d.triangles.size() <= mc.triangles.size() / 10);
  auto dist = [&](const Vec3& p) { return e.distance(p); };
  const auto dd = distance_to_function(sample_surface(d, 1.0), dist);
  const auto dm = distance_to_function(sample_surface(mc, 1.0), dist);
  CHECK(dd.mean <= dm.mean);
  CHECK(enclosed_volume_mm3(d) == Approx(e.volume_mm3()).epsilon(0.02));

  // Same seed, same mesh; a different seed still meets the criteria.
  const Mesh again = delaunay_surface(f.values, f.geom, f.iso, o);
  CHECK(again.vertices == d.vertices);
  CHECK(again.triangles == d.triangles);
  o.seed = 99;
  const Mesh other = delaunay_surface(f.values, f.geom, f.iso, o);
  CHECK(analyse_topology(other).closed());
}

TEST_CASE("Delaunay surface: 1.5 x 1.5 x 8 mm image field, mean error <= 0.5 mm",
          "[meshing][delaunay]") {
  test::EllipsoidCase e;
  e.size = {67, 67, 13};
  e.spacing = {1.5, 1.5, 8};
  const Volume img = e.image(1000, 100);
  LabelVolume l = e.labels();
  FieldOptions fo;
  fo.sigma_mm = 1.5;
  const SurfaceField f = make_surface_field(l, fo, &img, 550);
  DelaunayOptions o;
  o.facet_size_mm = 6;
  o.facet_distance_mm = 0.2;
  const Mesh d = delaunay_surface(f.values, f.geom, f.iso, o);
  REQUIRE(analyse_topology(d).closed());
  REQUIRE(analyse_topology(d).oriented());
  CHECK(angle_stats(d).min_deg >= 25);
  const auto dd =
      distance_to_function(sample_surface(d, 1.0), [&](const Vec3& p) { return e.distance(p); });
  CHECK(dd.mean <= 0.5);
  CHECK(dd.max <= 3.0);
  CHECK(enclosed_volume_mm3(d) == Approx(e.volume_mm3()).epsilon(0.03));
}

TEST_CASE("Delaunay surface: bad criteria and empty fields are clear errors",
          "[meshing][delaunay]") {
  VolumeGeometry g;
  g.size = {10, 10, 10};
  std::vector<float> f(g.voxel_count(), 0.f);
  DelaunayOptions o;
  REQUIRE_THROWS_WITH(delaunay_surface(f, g, 0.5f, o), Catch::Contains("no sample is inside"));
  f[g.index(5, 5, 5)] = 1;
  o.facet_angle_deg = 40;
  REQUIRE_THROWS_WITH(delaunay_surface(f, g, 0.5f, o), Catch::Contains("(0, 30]"));
}

TEST_CASE("meshing.DelaunaySurface node: image input matched, phase stamped, errors name phase",
          "[meshing][delaunay][node]") {
  test::EllipsoidCase e;
  e.size = {40, 40, 12};
  e.spacing = {1.5, 1.5, 6};
  e.centre = {30, 30, 33};
  e.semi_axes = {14, 12, 24};
  auto img = std::make_shared<Volume>(e.image(1000, 100));
  auto l = std::make_shared<LabelVolume>(e.labels());
  l->source_level = 550;
  l->cine.phase_index = 5;
  l->cine.phase_count = 20;
  l->cine.trigger_time_ms = 200;
  auto rig = test::make_node("meshing.DelaunaySurface", {{"sigma", 1.0}});
  rig.ctx->set<LabelVolume>("labels", l, 5);
  rig.ctx->set<Volume>("image", img, 5);
  rig.fire();
  const auto out = rig.ctx->out<Mesh>("mesh");
  REQUIRE(out.size() == 1);
  CHECK(out[0]->phase_index == 5);
  CHECK(out[0]->trigger_time_ms == 200);
  REQUIRE(rig.ctx->infos.size() == 1);
  CHECK_THAT(rig.ctx->infos[0], Catch::Contains("image field"));
  CHECK(enclosed_volume_mm3(*out[0]) == Approx(e.volume_mm3()).epsilon(0.05));

  auto empty = std::make_shared<LabelVolume>(*l);
  std::fill(empty->labels.begin(), empty->labels.end(), 0);
  rig.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(empty), 5);
  REQUIRE_THROWS_WITH(rig.fire(), Catch::Contains("phase 5 of 20"));

  auto small = std::make_shared<Volume>(*img);
  small->geom.size = {20, 20, 12};
  small->voxels.resize(20 * 20 * 12);
  rig.ctx->set<LabelVolume>("labels", l, 5);
  rig.ctx->set<Volume>("image", std::shared_ptr<const Volume>(small), 5);
  REQUIRE_THROWS_WITH(rig.fire(), Catch::Contains("geometry"));
}
