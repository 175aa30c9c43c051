// tests/nodes/segmentation/binary_ops_test.cpp — segmentation.Threshold, segmentation.Morphology
// and segmentation.Components: Otsu and fixed levels, mm radii on anisotropic grids, 6- and
// 26-connected components, seeds in patient mm, the errors for empty or full results, and the
// chain on the enhanced phantom against its analytic LV blood pool.
#include "nodes/segmentation/binary_ops.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "core/phantom/phantom_image.hpp"
#include "core/phantom/phantom_model.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::segmentation;

namespace {
Volume bimodal(int n, float lo, float hi) {
  Volume v;
  v.geom.size = {n, n, n};
  v.voxels.resize(v.geom.voxel_count());
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double r = std::hypot(i - n / 2.0, j - n / 2.0, k - n / 2.0);
        v.voxels[v.geom.index(i, j, k)] = (r < n / 4.0 ? hi : lo) + float((i * 7 + j * 3 + k) % 5);
      }
  return v;
}
LabelVolume box(std::array<int, 3> size, std::array<double, 3> spacing) {
  LabelVolume l;
  l.geom.size = size;
  l.geom.spacing = spacing;
  for (int a = 0; a < 3; ++a) l.geom.index_to_patient(a, a) = spacing[a];
  l.labels.assign(l.geom.voxel_count(), 0);
  return l;
}
}  // namespace

TEST_CASE("Otsu level separates two classes; threshold keeps geometry and cine",
          "[segmentation][threshold]") {
  Volume v = bimodal(24, 100, 900);
  v.cine.phase_index = 4;
  const double level = otsu_level(v);
  CHECK(level >= 104);  // above every background value (100..104)
  CHECK(level < 900);
  const LabelVolume l = threshold_above(v, level);
  CHECK(l.geom.size == v.geom.size);
  CHECK(l.cine.phase_index == 4);
  CHECK(l.source_level == level);
  std::size_t bright = 0;
  for (float x : v.voxels) bright += x >= 900;
  CHECK(count_foreground(l) == bright);
}

TEST_CASE("segmentation.Threshold node: methods, and errors naming phase and level",
          "[segmentation][threshold][node]") {
  auto v = std::make_shared<Volume>(bimodal(20, 100, 900));
  v->cine.phase_index = 7;
  v->cine.phase_count = 20;
  for (const char* method : {"otsu", "fraction", "fixed"}) {
    auto rig = test::make_node(
        "segmentation.Threshold",
        {{"method", method}, {"level", std::string(method) == "fixed" ? 500.0 : 0.5}});
    rig.ctx->set<Volume>("volume", std::shared_ptr<const Volume>(v));
    rig.fire();
    const auto out = rig.ctx->out<LabelVolume>("labels");
    REQUIRE(out.size() == 1);
    INFO(method);
    CHECK(count_foreground(*out[0]) > 0);
    CHECK(count_foreground(*out[0]) < out[0]->labels.size());
    CHECK_THAT(rig.ctx->infos.at(0), Catch::Contains("phase 7 of 20"));
  }
  auto high = test::make_node("segmentation.Threshold", {{"method", "fixed"}, {"level", 5000.0}});
  high.ctx->set<Volume>("volume", std::shared_ptr<const Volume>(v));
  REQUIRE_THROWS_WITH(high.fire(), Catch::Contains("phase 7 of 20") && Catch::Contains("5000") &&
                                       Catch::Contains("no foreground"));
  auto low = test::make_node("segmentation.Threshold", {{"method", "fixed"}, {"level", 10.0}});
  low.ctx->set<Volume>("volume", std::shared_ptr<const Volume>(v));
  REQUIRE_THROWS_WITH(
      low.fire(), Catch::Contains("phase 7 of 20") && Catch::Contains("every voxel foreground"));
  const NodeDecl* d = NodeRegistry::instance().find("segmentation.Threshold");
  REQUIRE(d != nullptr);
  Params bad(*d, json{{"method", "fraction"}, {"level", 1.5}}, {});
  REQUIRE_THROWS_WITH(d->factory()->configure(bad), Catch::Contains("[0, 1]"));
}

TEST_CASE("morphology radius is in mm: anisotropic element, open removes specks, close fills",
          "[segmentation][morphology]") {
  LabelVolume l = box({30, 30, 10}, {1, 1, 4});
  CHECK(element_radius_voxels(l.geom, 3.0) == std::array<int, 3>{3, 3, 0});
  CHECK(element_radius_voxels(l.geom, 4.0) == std::array<int, 3>{4, 4, 1});
  // A 12 x 12 x 4 block with a one-voxel hole, and a lone speck.
  for (int k = 3; k < 7; ++k)
    for (int j = 8; j < 20; ++j)
      for (int i = 8; i < 20; ++i) l.labels[l.geom.index(i, j, k)] = 1;
  l.labels[l.geom.index(14, 14, 4)] = 0;
  l.labels[l.geom.index(2, 2, 8)] = 1;
  const LabelVolume opened = open(l, 2.0);
  CHECK(opened.at(2, 2, 8) == 0);  // speck gone
  CHECK(opened.at(9, 9, 3) == 1);  // block kept (radius 2 mm spans 0 slices at 4 mm)
  CHECK(opened.at(8, 8, 3) == 0);  // block corners rounded by the disc
  const LabelVolume closed = close(l, 2.0);
  CHECK(closed.at(14, 14, 4) == 1);  // hole filled
  // Erosion with 4 mm reaches one slice: the block's top and bottom slices go.
  const LabelVolume eroded = erode(l, 4.0);
  CHECK(eroded.at(14, 14, 3) == 0);
  CHECK(eroded.at(13, 13, 5) == 1);
  const LabelVolume grown = dilate(l, 4.0);
  CHECK(grown.at(14, 14, 2) == 1);
  CHECK(grown.at(14, 14, 1) == 0);
}

TEST_CASE("connected components: sizes, order, 6 vs 26 connectivity, seeds in mm",
          "[segmentation][components]") {
  LabelVolume l = box({10, 10, 10}, {2, 2, 2});
  l.geom.index_to_patient = Mat4::translation({-10, 5, 0}) * l.geom.index_to_patient;
  for (int i = 0; i < 5; ++i) l.labels[l.geom.index(i, 0, 0)] = 1;  // 5 voxels
  l.labels[l.geom.index(7, 7, 7)] = 1;                              // 2 voxels touching
  l.labels[l.geom.index(8, 8, 8)] = 1;                              // only at a corner
  const auto c6 = connected_components(l, Connectivity::Six);
  REQUIRE(c6.sizes == std::vector<std::size_t>{5, 1, 1});
  const auto c26 = connected_components(l, Connectivity::TwentySix);
  REQUIRE(c26.sizes == std::vector<std::size_t>{5, 2});

  auto in = std::make_shared<LabelVolume>(l);
  in->cine.phase_index = 1;
  in->cine.phase_count = 2;
  auto largest = test::make_node("segmentation.Components");
  largest.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(in));
  largest.fire();
  CHECK(count_foreground(*largest.ctx->out<LabelVolume>("labels").at(0)) == 5);
  CHECK_THAT(largest.ctx->infos.at(0), Catch::Contains("3 components"));
  // Seed at voxel (7, 7, 7): patient (-10 + 14, 5 + 14, 14).
  auto seeded =
      test::make_node("segmentation.Components",
                      {{"select", "seed"}, {"seed", {4.0, 19.0, 14.0}}, {"connectivity", "26"}});
  seeded.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(in));
  seeded.fire();
  const auto kept = seeded.ctx->out<LabelVolume>("labels").at(0);
  CHECK(count_foreground(*kept) == 2);
  CHECK(kept->at(8, 8, 8) == 1);
  auto miss =
      test::make_node("segmentation.Components", {{"select", "seed"}, {"seed", {0.0, 5.0, 0.0}}});
  miss.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(in));
  REQUIRE_THROWS_WITH(miss.fire(), Catch::Contains("phase 1 of 2") &&
                                       Catch::Contains("background") &&
                                       Catch::Contains("the volume spans x -10.0..8.0"));
  auto outside =
      test::make_node("segmentation.Components", {{"select", "seed"}, {"seed", {-50.0, 0.0, 0.0}}});
  outside.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(in));
  // The message says where the volume is, in patient mm, so a user can pick a seed inside.
  REQUIRE_THROWS_WITH(outside.fire(),
                      Catch::Contains("outside the volume") &&
                          Catch::Contains("the volume spans x -10.0..8.0, y 5.0..23.0, z "
                                          "0.0..18.0 mm (patient LPS, voxel centres; centre "
                                          "(-1.0, 14.0, 9.0) mm; 10 x 10 x 10 voxels)"));
  auto empty = std::make_shared<LabelVolume>(*in);
  std::fill(empty->labels.begin(), empty->labels.end(), 0);
  auto none = test::make_node("segmentation.Components");
  none.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(empty));
  REQUIRE_THROWS_WITH(none.fire(), Catch::Contains("no foreground voxel"));
}

TEST_CASE("threshold + components on the enhanced phantom find the LV blood pool",
          "[segmentation][phantom]") {
  phantom::PhantomOptions o;
  o.phases = 2;
  const phantom::HeartModel model(o);
  for (int phase : {0, 1}) {
    const Volume v = phantom::render_phase(model, phase);
    const LabelVolume t = threshold_above(v, otsu_level(v));
    // Seed at the LV centre (heart frame (0, 0, c)).
    const Vec3 seed = model.to_patient(model.shape(phase).lv_blood.centre);
    std::array<int, 3> ijk{};
    REQUIRE(patient_to_voxel(t.geom, seed, ijk));
    const auto cc = connected_components(t, Connectivity::Six);
    const std::int32_t which = cc.id[t.geom.index(ijk[0], ijk[1], ijk[2])];
    REQUIRE(which > 0);
    const LabelVolume lv = keep_component(t, cc, which, 1);
    const std::vector<float> frac = phantom::lv_blood_fraction(model, phase);
    double inter = 0, a = 0, b = 0;
    for (std::size_t n = 0; n < frac.size(); ++n) {
      const double truth = frac[n] > 0.5;
      inter += truth * lv.labels[n];
      a += truth;
      b += lv.labels[n];
    }
    INFO("phase " << phase);
    CHECK(2 * inter / (a + b) > 0.95);  // Dice
    CHECK(b * voxel_volume_ml(t.geom) == Approx(model.lv_volume_ml(phase)).epsilon(0.08));
  }
}
