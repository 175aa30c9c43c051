// tests/nodes/segmentation/snake_nodes_test.cpp — the snake nodes in graphs (io.Phantom ->
// segmentation.ManualContour -> segmentation.SnakePropagation / BSplineSnake -> core.Sink) and
// segmentation.ManualContour's parsing and its errors for bad contours.
#include <catch2/catch.hpp>

#include "core/graph/executor.hpp"
#include "core/nodes/basic_nodes.hpp"
#include "core/phantom/phantom_model.hpp"
#include "nodes/segmentation/manual_contour.hpp"
#include "nodes/segmentation/snake_propagation.hpp"
#include "snake_phantom.hpp"
#include "snake_synthetic.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::snake;
namespace st = cathflow::snake::test;

namespace {

phantom::PhantomOptions small_phantom() {
  phantom::PhantomOptions po;
  po.contrast = "unenhanced";
  po.phases = 4;
  po.slices = 8;
  po.matrix = 128;
  po.spacing = Vec3{2.0, 2.0, 10.0};
  return po;
}

json phantom_params(const phantom::PhantomOptions& po) {
  return json{{"phases", po.phases},
              {"slices", po.slices},
              {"matrix", po.matrix},
              {"spacing", json::array({po.spacing.x, po.spacing.y, po.spacing.z})},
              {"contrast", po.contrast}};
}

/// A pixel circle of half the LV radius on slice k at phase 0, as ManualContour JSON.
std::string start_contour_json(const phantom::HeartModel& m, int k) {
  const auto truth = st::lv_truth_polygon(m, 0, k);
  REQUIRE(truth);
  json pts = json::array();
  for (const auto& q : st::half_radius_circle(*truth, 24)) pts.push_back(json::array({q.x, q.y}));
  return json{
      {"coordinates", "pixel"},
      {"contours",
       json::array({json{{"label", "lv_endo"}, {"slice", k}, {"phase", 0}, {"points", pts}}})}}
      .dump();
}

const SinkNode* sink(const Executor& ex, const char* id) {
  auto* s = dynamic_cast<SinkNode*>(ex.node(id));
  REQUIRE(s);
  return s;
}

}  // namespace

TEST_CASE("SnakePropagation in a graph: phantom -> manual start -> one ContourStack per phase",
          "[snake][graph]") {
  const phantom::PhantomOptions po = small_phantom();
  const phantom::HeartModel model(po);
  const int k0 = po.slices / 2;
  Graph g;
  g.add_node("phantom", "io.Phantom", phantom_params(po));
  g.add_node("start", "segmentation.ManualContour",
             json{{"contours", start_contour_json(model, k0)}});
  g.add_node("snakes", "segmentation.SnakePropagation");
  g.add_node("out", "core.Sink", json{{"keep_payloads", 100}});
  g.add_node("diag", "core.Sink");
  g.add_link("phantom.volume", "start.volume");
  g.add_link("phantom.volume", "snakes.volumes");
  g.add_link("start.contours", "snakes.initial");
  g.add_link("snakes.contours", "out.in");
  g.add_link("snakes.diagnostics", "diag.in");
  Executor ex(g);
  const RunResult r = ex.run();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  const auto recs = sink(ex, "out")->records();
  REQUIRE(static_cast<int>(recs.size()) == po.phases);
  const VolumeGeometry geom = model.geometry();
  std::vector<bool> seen(po.phases, false);
  for (const auto& rec : recs) {
    CHECK(rec.type == "ContourStack");
    CHECK(rec.set_size == po.phases);
    const auto* st = static_cast<const ContourStack*>(rec.payload);
    REQUIRE(st);
    REQUIRE(st->phase_index == rec.set_index);
    // The series' RR interval travels with the contours (on to the serial-section meshes).
    CHECK(st->nominal_interval_ms == Approx(model.nominal_interval_ms()));
    seen[st->phase_index] = true;
    CHECK(st->slices.size() >= 3);
    // The start slice at every phase is close to the truth.
    const ContourSlice* mid = nullptr;
    for (const auto& sl : st->slices)
      if (sl.slice_index == k0) mid = &sl;
    REQUIRE(mid);
    REQUIRE(mid->contours.size() == 1);
    const Contour& c = mid->contours[0];
    CHECK(c.label == "lv_endo");
    CHECK_FALSE(c.flagged);
    CHECK(c.converged);
    CHECK(c.iterations > 0);
    CHECK(c.control_points.size() == 16);
    std::vector<Point2> px;
    for (const auto& q : c.samples) px.push_back(patient_to_pixel(geom, k0, q, "sample"));
    const auto truth = st::lv_truth_polygon(model, st->phase_index, k0);
    REQUIRE(truth);
    const double d = st::dice_polygons(px, *truth, geom.size[0], geom.size[1]);
    INFO("phase " << st->phase_index << " Dice " << d);
    CHECK(d >= 0.93);
    // Slices carry their plane.
    CHECK(std::abs(norm(mid->normal) - 1) < 1e-9);
  }
  for (bool s : seen) CHECK(s);
  const auto drec = sink(ex, "diag")->records();
  REQUIRE(drec.size() == 1);
  const json diag = json::parse(drec[0].value);
  CHECK(diag["format"] == "cathflow-snake-diagnostics");
  CHECK(diag["start"]["slice"] == k0);
  CHECK(diag["entries"].size() >= static_cast<std::size_t>(3 * po.phases));
  for (const auto& e : diag["entries"]) {
    CHECK(e.contains("converged"));
    CHECK(e.contains("iterations"));
    CHECK(e.contains("energy"));
  }
}

TEST_CASE("BSplineSnake in a graph converges the given contours of each phase", "[snake][graph]") {
  phantom::PhantomOptions po = small_phantom();
  po.phases = 2;
  const phantom::HeartModel model(po);
  const int k0 = po.slices / 2;
  Graph g;
  g.add_node("phantom", "io.Phantom", phantom_params(po));
  // Start contours on phase 0 only: phase 1's stack is empty and passes through empty.
  g.add_node("start", "segmentation.ManualContour",
             json{{"contours", start_contour_json(model, k0)}});
  g.add_node("snake", "segmentation.BSplineSnake", json{{"control_points", 12}});
  g.add_node("out", "core.Sink", json{{"keep_payloads", 100}});
  g.add_link("phantom.volume", "start.volume");
  g.add_link("phantom.volume", "snake.volume");
  g.add_link("start.contours", "snake.initial");
  g.add_link("snake.contours", "out.in");
  Executor ex(g);
  const RunResult r = ex.run();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  const auto recs = sink(ex, "out")->records();
  REQUIRE(recs.size() == 2);
  for (const auto& rec : recs) {
    const auto* st = static_cast<const ContourStack*>(rec.payload);
    if (st->phase_index != 0) {
      CHECK(st->slices.empty());
      continue;
    }
    REQUIRE(st->slices.size() == 1);
    const Contour& c = st->slices[0].contours.at(0);
    CHECK(c.control_points.size() == 12);
    std::vector<Point2> px;
    for (const auto& q : c.samples)
      px.push_back(patient_to_pixel(model.geometry(), k0, q, "sample"));
    const auto truth = st::lv_truth_polygon(model, 0, k0);
    REQUIRE(truth);
    CHECK(st::dice_polygons(px, *truth, po.matrix, po.matrix) >= 0.93);
  }
}

TEST_CASE("ManualContour: formats, coordinates and clear errors", "[snake][manual]") {
  Volume v;
  v.geom.size = {64, 48, 5};
  v.geom.spacing = {1.5, 1.5, 8};
  v.geom.index_to_patient = Mat4::from_axes({1.5, 0, 0}, {0, 1.5, 0}, {0, 0, 8}, {-40, -30, 100});
  v.voxels.assign(v.geom.voxel_count(), 0.f);
  v.cine.phase_index = 1;
  v.cine.phase_count = 3;
  const json good =
      json::parse(R"({"format": "cathflow-contours", "version": 1, "coordinates": "pixel",
    "contours": [{"label": "lv_endo", "slice": 2, "phase": 1, "points": [[10, 10], [20, 10], [20, 20], [10, 20]]},
                 {"label": "rv_endo", "slice": 2, "phase": 0, "points": [[30, 10], [40, 10], [40, 20]]},
                 {"label": "lv_endo", "phase": 1, "coordinates": "patient",
                  "points": [[-25, -15, 124], [-10, -15, 124], [-10, -5, 124]]}]})");
  const auto specs = parse_manual_contours(good, "pixel", "test");
  REQUIRE(specs.size() == 3);
  const ContourStack st = manual_contour_stack(specs, v, "test");
  CHECK(st.phase_index == 1);
  REQUIRE(st.slices.size() == 2);  // slice 2 (pixel) and slice 3 (patient z = 124 mm)
  CHECK(st.slices[0].slice_index == 2);
  CHECK(st.slices[1].slice_index == 3);
  const Contour& c = st.slices[0].contours.at(0);
  CHECK(c.label == "lv_endo");
  CHECK(c.control_points.size() == 4);
  CHECK(c.control_points[0].x == Approx(-40 + 15));
  CHECK(c.control_points[0].z == Approx(116));
  CHECK(c.samples.size() >= 80);
  // Bare array, defaults.
  CHECK(parse_manual_contours(json::parse(R"([{"slice": 0, "points": [[1,1],[5,1],[5,5]]}])"),
                              "pixel", "x")[0]
            .label == "contour");

  auto err = [&](const std::string& text) {
    try {
      const auto s = parse_manual_contours(json::parse(text), "pixel", "param 'contours'");
      manual_contour_stack(s, v, "param 'contours'");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK_THAT(err(R"([{"slice": 1, "phase": 1, "points": [[1,1],[5,1]]}])"),
             Catch::Contains("at least 3 points") && Catch::Contains("/0/points"));
  CHECK_THAT(err(R"([{"slice": 1, "phase": 1, "points": [[1,1],[70,1],[5,5]]}])"),
             Catch::Contains("outside the 64x48 image") && Catch::Contains("point 1") &&
                 Catch::Contains("the volume spans x "));
  CHECK_THAT(err(R"([{"slice": 1, "phase": 1, "points": [[0,0],[10,10],[10,0],[0,10]]}])"),
             Catch::Contains("intersects itself"));
  CHECK_THAT(err(R"([{"slice": 9, "phase": 1, "points": [[1,1],[5,1],[5,5]]}])"),
             Catch::Contains("slice 9 is out of range") && Catch::Contains("the volume spans x "));
  CHECK_THAT(err(R"([{"slice": 1, "phase": 7, "points": [[1,1],[5,1],[5,5]]}])"),
             Catch::Contains("phase 7 is out of range"));
  CHECK_THAT(err(R"([{"phase": 1, "points": [[1,1],[5,1],[5,5]]}])"),
             Catch::Contains("need the slice index"));
  CHECK_THAT(err(R"([{"slice": 1, "phase": 1, "points": [[1,1],[5,"a"],[5,5]]}])"),
             Catch::Contains("/0/points/1") && Catch::Contains("[column, row]"));
  CHECK_THAT(err(R"([{"slice": 1, "phase": 1, "points": [[1,1],[2,2],[3,3]]}])"),
             Catch::Contains("no area"));
  CHECK_THAT(
      err(R"([{"slice": 1, "phase": 1, "coordinates": "patient", "points": [[-25,-15,150],[-10,-15,150],[-10,-5,150]]}])"),
      Catch::Contains("slice steps off the plane"));
  CHECK_THAT(err(R"({"format": "something-else", "contours": []})"), Catch::Contains("/format"));
  CHECK_THAT(err(R"({"version": 2, "contours": []})"), Catch::Contains("newer"));
  CHECK_THAT(err(R"({"coordinates": "world", "contours": []})"),
             Catch::Contains("\"pixel\" or \"patient\""));
}

TEST_CASE("ManualContour in a graph: a bad contour fails the node with its reason",
          "[snake][manual][graph]") {
  const phantom::PhantomOptions po = small_phantom();
  Graph g;
  g.add_node("phantom", "io.Phantom", phantom_params(po));
  g.add_node(
      "start", "segmentation.ManualContour",
      json{{"contours",
            R"([{"label": "lv_endo", "slice": 3, "points": [[10, 10], [500, 10], [20, 20]]}])"}});
  g.add_node("out", "core.Sink", json{{"keep_payloads", 100}});
  g.add_link("phantom.volume", "start.volume");
  g.add_link("start.contours", "out.in");
  const RunResult r = run_graph(g);
  CHECK(r.status == RunStatus::Error);
  CHECK(r.failed_node == "start");
  CHECK_THAT(r.message, Catch::Contains("outside the 128x128 image"));
  Graph g2;
  g2.add_node("phantom", "io.Phantom", phantom_params(po));
  g2.add_node("start", "segmentation.ManualContour", json{{"contours", "{not json"}});
  g2.add_link("phantom.volume", "start.volume");
  const RunResult r2 = run_graph(g2);
  CHECK(r2.status != RunStatus::Ok);
  CHECK_THAT(r2.message, Catch::Contains("param 'contours'"));
}
