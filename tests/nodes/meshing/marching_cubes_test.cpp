// tests/nodes/meshing/marching_cubes_test.cpp — marching cubes: the generated case table, closed
// and oriented output for every single-cube configuration and for random volumes, accuracy on
// an analytic ellipsoid, handedness of the voxel->patient map, and the node's errors.
#include "nodes/meshing/marching_cubes.hpp"

#include <catch2/catch.hpp>
#include <random>
#include <set>

#include "nodes/meshing/mesh_analysis.hpp"
#include "shapes_support.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::meshing;

namespace {
void require_closed_oriented(const Mesh& m) {
  const Topology t = analyse_topology(m);
  INFO("boundary " << t.boundary_edges << " nonmanifold edges " << t.nonmanifold_edges
                   << " nonmanifold vertices " << t.nonmanifold_vertices << " misoriented "
                   << t.misoriented_edges);
  REQUIRE(t.closed());
  REQUIRE(t.manifold());
  REQUIRE(t.oriented());
}
}  // namespace

TEST_CASE("marching cubes: every one of the 256 single-cube cases is closed and outward",
          "[meshing][mc]") {
  VolumeGeometry g;
  g.size = {2, 2, 2};
  for (int config = 0; config < 256; ++config) {
    std::vector<float> f(8);
    for (int c = 0; c < 8; ++c) f[g.index(c & 1, (c >> 1) & 1, (c >> 2) & 1)] = (config >> c) & 1;
    const Mesh m = marching_cubes(f.data(), g, 0.5f);
    INFO("config " << config);
    if (config == 0) {
      REQUIRE(m.triangles.empty());
      continue;
    }
    require_closed_oriented(m);
    REQUIRE(enclosed_volume_mm3(m) > 0);
    // Complementary configurations cut the same cube edges.
    std::size_t cut = 0;
    for (int e = 0; e < 12; ++e) {
      const auto c = mc_edge_corners(e);
      cut += ((config >> c[0]) & 1) != ((config >> c[1]) & 1);
    }
    std::set<std::uint8_t> used;
    for (const auto& t : mc_case_triangles(config)) used.insert(t.begin(), t.end());
    REQUIRE(used.size() == cut);
  }
}

TEST_CASE("marching cubes: random binary and grey volumes give closed oriented manifolds",
          "[meshing][mc]") {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    VolumeGeometry g;
    g.size = {9 + trial % 3, 8, 7 + trial % 2};
    std::vector<float> f(g.voxel_count());
    std::uniform_real_distribution<float> u(0, 1);
    for (auto& v : f) v = trial % 2 ? u(rng) : float(u(rng) < 0.45f);
    const Mesh m = marching_cubes(f.data(), g, 0.5f);
    INFO("trial " << trial);
    require_closed_oriented(m);
    REQUIRE(enclosed_volume_mm3(m) > 0);
    // Euler characteristic of a closed orientable surface is even.
    std::set<std::pair<std::uint32_t, std::uint32_t>> edges;
    for (const auto& t : m.triangles)
      for (int a = 0; a < 3; ++a)
        edges.insert({std::min(t[a], t[(a + 1) % 3]), std::max(t[a], t[(a + 1) % 3])});
    const long chi = long(m.vertices.size()) - long(edges.size()) + long(m.triangles.size());
    REQUIRE(chi % 2 == 0);
  }
}

TEST_CASE("marching cubes: 1 mm ellipsoid within a quarter voxel, volume within 1 %",
          "[meshing][mc]") {
  test::EllipsoidCase e;
  const LabelVolume l = e.labels();
  const std::vector<float> f = label_indicator(l, 0, 0);
  const Mesh m = marching_cubes(f.data(), l.geom, 0.5f);
  require_closed_oriented(m);
  REQUIRE(analyse_topology(m).components == 1);
  REQUIRE(enclosed_volume_mm3(m) == Approx(e.volume_mm3()).epsilon(0.01));
  const auto d =
      distance_to_function(sample_surface(m, 1.0), [&](const Vec3& p) { return e.distance(p); });
  CHECK(d.mean < 0.25);
  CHECK(d.max < 0.9);
}

TEST_CASE("marching cubes: oblique and mirrored voxel->patient maps keep outward normals",
          "[meshing][mc]") {
  test::EllipsoidCase e;
  e.size = {40, 40, 20};
  e.spacing = {1.5, 1.5, 4};
  e.centre = {30, 30, 40};
  e.semi_axes = {15, 12, 25};
  const double c = std::cos(0.6), s = std::sin(0.6);
  e.rotation = Mat4::from_axes({c, s, 0}, {-s * 0.8, c * 0.8, 0.6}, {s * 0.6, -c * 0.6, 0.8}, {});
  e.offset = {-20, 35, -100};
  for (bool mirror : {false, true}) {
    test::EllipsoidCase m = e;
    if (mirror)
      for (int r = 0; r < 3; ++r) m.rotation(r, 2) = -m.rotation(r, 2);
    const LabelVolume l = m.labels();
    const std::vector<float> f = label_indicator(l, 0, 0);
    const Mesh mesh = marching_cubes(f.data(), l.geom, 0.5f);
    require_closed_oriented(mesh);
    REQUIRE(enclosed_volume_mm3(mesh) == Approx(m.volume_mm3()).epsilon(0.03));
    const auto d = distance_to_function(sample_surface(mesh, 0.5),
                                        [&](const Vec3& p) { return m.distance(p); });
    CHECK(d.mean < 1.0);
  }
}

TEST_CASE("marching cubes: grey-level image field is sub-voxel accurate at 8 mm slices",
          "[meshing][mc]") {
  test::EllipsoidCase e;
  e.size = {67, 67, 13};
  e.spacing = {1.5, 1.5, 8};
  const Volume img = e.image(1000, 100);
  LabelVolume l = e.labels();
  l.source_level = 550;  // half way between the image's dark and bright levels
  const SurfaceField mask = make_surface_field(l, FieldOptions{});
  const SurfaceField grey = make_surface_field(l, FieldOptions{}, &img, 550);
  const Mesh mm = marching_cubes(mask.values.data(), mask.geom, mask.iso);
  const Mesh mg = marching_cubes(grey.values.data(), grey.geom, grey.iso);
  require_closed_oriented(mg);
  auto dist = [&](const Vec3& p) { return e.distance(p); };
  const auto dm = distance_to_function(sample_surface(mm, 0.5), dist);
  const auto dg = distance_to_function(sample_surface(mg, 0.5), dist);
  CHECK(dg.mean < dm.mean);
  CHECK(dg.mean < 0.6);
  CHECK(enclosed_volume_mm3(mg) == Approx(e.volume_mm3()).epsilon(0.02));
}

TEST_CASE("meshing.MarchingCubes node: mesh carries the phase; empty labels are an error",
          "[meshing][mc][node]") {
  auto rig = test::make_node("meshing.MarchingCubes");
  test::EllipsoidCase e;
  e.size = {40, 40, 40};
  e.centre = {20, 20, 20};
  e.semi_axes = {10, 12, 14};
  auto l = std::make_shared<LabelVolume>(e.labels());
  l->cine.phase_index = 3;
  l->cine.phase_count = 20;
  l->cine.trigger_time_ms = 120;
  rig.ctx->set<LabelVolume>("labels", l);
  rig.fire();
  const auto out = rig.ctx->out<Mesh>("mesh");
  REQUIRE(out.size() == 1);
  CHECK(out[0]->phase_index == 3);
  CHECK(out[0]->trigger_time_ms == 120);
  CHECK(enclosed_volume_mm3(*out[0]) > 0);

  auto empty = std::make_shared<LabelVolume>(*l);
  std::fill(empty->labels.begin(), empty->labels.end(), 0);
  rig.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(empty));
  REQUIRE_THROWS_WITH(rig.fire(),
                      Catch::Contains("phase 3 of 20") && Catch::Contains("no foreground voxel"));
  auto img = test::make_node("meshing.MarchingCubes", {{"field", "image"}});
  img.ctx->set<LabelVolume>("labels", l);
  REQUIRE_THROWS_WITH(img.fire(), Catch::Contains("input 'image' is not connected"));
}
