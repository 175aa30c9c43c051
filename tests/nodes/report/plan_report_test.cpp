// report.PlanReport: volumes by summation of discs from synthetic label volumes of known volume,
// ED / ES / EF from the data, the sanity-check warnings (volume range, slice-area jumps between
// slices and phases, the image border, open meshes, the segmentation's own), a single phase
// without EF, the patient header, and truth columns only when a truth is given.
#include "nodes/report/plan_report.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>

#include "core/phantom/phantom_model.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using report::json;

namespace {

constexpr double kSx = 1.25, kSy = 1.25, kSz = 4.0;  // mm

CineInfo patient_cine(int phase, int phases) {
  CineInfo c;
  c.phase_index = phase;
  c.phase_count = phases;
  c.trigger_time_ms = 40.0 * phase;
  c.nominal_interval_ms = 40.0 * phases;
  c.series_uid = "1.2.3.4";
  c.patient_name = "Doe^Jane";
  c.patient_id = "PID-0042";
  c.study_date = "20120000";
  c.series_description = "CINE SAX";
  c.manufacturer = "GE MEDICAL SYSTEMS";
  return c;
}

// A vertical cylinder (axis along k) of radius r (mm) over slices [k0, k1), centred at (cx, cy).
std::shared_ptr<LabelVolume> cylinder(double r, int k0, int k1, CineInfo cine, int n = 80,
                                      int nz = 12, double cx = 40, double cy = 40) {
  auto l = std::make_shared<LabelVolume>();
  l->geom.size = {n, n, nz};
  l->geom.spacing = {kSx, kSy, kSz};
  l->labels.assign(l->geom.voxel_count(), 0);
  for (int k = k0; k < k1; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double x = (i - cx) * kSx, y = (j - cy) * kSy;
        if (x * x + y * y <= r * r) l->labels[l->geom.index(i, j, k)] = 1;
      }
  l->cine = std::move(cine);
  return l;
}

// A sphere of radius r (mm) at the centre of a 1 mm grid.
std::shared_ptr<LabelVolume> sphere(double r, CineInfo cine) {
  const int n = 80;
  auto l = std::make_shared<LabelVolume>();
  l->geom.size = {n, n, n};
  l->geom.spacing = {1, 1, 1};
  l->labels.assign(l->geom.voxel_count(), 0);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double x = i - 39.5, y = j - 39.5, z = k - 39.5;
        if (x * x + y * y + z * z <= r * r) l->labels[l->geom.index(i, j, k)] = 1;
      }
  l->cine = std::move(cine);
  return l;
}

// Voxels of one slice of a label volume.
std::size_t slice_voxels(const LabelVolume& l, int k) {
  std::size_t n = 0;
  for (int j = 0; j < l.geom.size[1]; ++j)
    for (int i = 0; i < l.geom.size[0]; ++i) n += l.at(i, j, k) > 0;
  return n;
}

// An octahedron (closed, outward-oriented), scaled.
std::shared_ptr<Mesh> octahedron(double s, int phase, int phases) {
  auto m = std::make_shared<Mesh>();
  m->vertices = {{s, 0, 0}, {-s, 0, 0}, {0, s, 0}, {0, -s, 0}, {0, 0, s}, {0, 0, -s}};
  m->triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                  {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  m->phase_index = phase;
  m->phase_count = phases;
  m->trigger_time_ms = 40.0 * phase;
  return m;
}

struct Run {
  json report;
  std::string html;
  std::vector<std::string> warnings;
};

// Feeds a PlanReport node the label volumes (one firing each, as the executor does for latest
// inputs), an optional mesh series and segmentation summary, and runs finish().
Run run_report(const std::string& name, const std::vector<std::shared_ptr<LabelVolume>>& labels,
               std::shared_ptr<const MeshSeries> series = nullptr, const std::string& seg = "",
               const json& params = json::object()) {
  auto rig = test::make_node("report.PlanReport", params);
  const auto dir = test::temp_dir(name);
  rig.ctx->out_dir_ = dir;
  std::uint64_t seq = 0;
  for (const auto& l : labels) {
    rig.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(l), seq++);
    rig.fire();
  }
  if (series) {
    rig.ctx->set<MeshSeries>("series", series, seq++);
    rig.fire();
  }
  if (!seg.empty()) {
    rig.ctx->set<std::string>("segmentation", std::make_shared<const std::string>(seg), seq++);
    rig.fire();
  }
  rig.node->finish(*rig.ctx);
  Run r;
  r.report = json::parse(test::read_text(dir / "report.json"));
  r.html = test::read_text(dir / "report.html");
  r.warnings = rig.ctx->warnings;
  return r;
}

std::string joined(const json& warnings) {
  std::string s;
  for (const auto& w : warnings) s += w.get<std::string>() + "\n";
  return s;
}

}  // namespace

TEST_CASE("report.PlanReport: volumes by summation of discs, ED, ES and EF from the data",
          "[report][plan]") {
  // Five phases of a cylinder over 8 of 12 slices; the radius (mm) per phase.
  const std::vector<double> radius = {22, 24, 25, 22, 20};
  std::vector<std::shared_ptr<LabelVolume>> labels;
  for (int p = 0; p < 5; ++p) labels.push_back(cylinder(radius[p], 2, 10, patient_cine(p, 5)));
  const Run r = run_report("plan_report_cylinders", labels);
  INFO(r.report.dump(1));
  REQUIRE(r.report["volumes"].size() == 5);
  for (int p = 0; p < 5; ++p) {
    const json& v = r.report["volumes"][p];
    CHECK(v["phase"] == p);
    CHECK(v["trigger_time_ms"].get<double>() == Approx(40.0 * p));
    // Exactly the label voxels x voxel volume ...
    std::size_t n = 0;
    for (int k = 0; k < 12; ++k) n += slice_voxels(*labels[p], k);
    CHECK(v["voxels"].get<std::size_t>() == n);
    CHECK(v["volume_ml"].get<double>() == Approx(n * kSx * kSy * kSz / 1000.0));
    // ... which is close to the cylinder's volume.
    const double analytic = M_PI * radius[p] * radius[p] * 8 * kSz / 1000.0;
    CHECK(v["volume_ml"].get<double>() == Approx(analytic).epsilon(0.03));
    CHECK(v["slice_area_mm2"].size() == 12);
    CHECK(v["slice_area_mm2"][0].get<double>() == 0);
    CHECK(!v.contains("truth_ml"));
  }
  CHECK(r.report["ed_phase"] == 2);
  CHECK(r.report["es_phase"] == 4);
  CHECK(r.report["ed_trigger_time_ms"].get<double>() == Approx(80));
  CHECK(r.report["es_trigger_time_ms"].get<double>() == Approx(160));
  const json& ef = r.report["ejection_fraction"];
  const double edv = r.report["volumes"][2]["volume_ml"].get<double>();
  const double esv = r.report["volumes"][4]["volume_ml"].get<double>();
  CHECK(ef["edv_ml"].get<double>() == Approx(edv));
  CHECK(ef["esv_ml"].get<double>() == Approx(esv));
  CHECK(ef["ef_percent"].get<double>() == Approx(100 * (edv - esv) / edv));
  CHECK(ef["ef_percent"].get<double>() == Approx(100 * (1 - 20.0 * 20 / (25.0 * 25))).margin(1.5));
  // A clean cavity: no warnings, none on the node either.
  CHECK(r.report["warnings"].empty());
  CHECK(r.warnings.empty());
  // The patient block, exactly as given, and a header that says it is patient data.
  const json& pat = r.report["patient"];
  CHECK(pat["source"] == "DICOM");
  CHECK(pat["name"] == "Doe^Jane");
  CHECK(pat["id"] == "PID-0042");
  CHECK(pat["study_date"] == "20120000");
  CHECK(pat["series_description"] == "CINE SAX");
  CHECK_THAT(r.html, Catch::Contains("patient data") && Catch::Contains("Doe^Jane") &&
                         Catch::Contains("PID-0042") && Catch::Contains("20120000") &&
                         Catch::Contains("CINE SAX"));
  // The volume curve is an SVG with ED and ES marked; the EF is printed.
  CHECK_THAT(r.html, Catch::Contains("<svg") && Catch::Contains(">ED</text>") &&
                         Catch::Contains(">ES</text>"));
  char efs[32];
  std::snprintf(efs, sizeof efs, "%.1f %%", ef["ef_percent"].get<double>());
  CHECK_THAT(r.html, Catch::Contains(efs));
  // No truth given: no truth, no phantom and no goals anywhere.
  CHECK(r.report["truth"].is_null());
  CHECK(!r.report.contains("truth_ejection_fraction"));
  CHECK(r.html.find("truth") == std::string::npos);
  CHECK(r.html.find("phantom") == std::string::npos);
  CHECK(r.html.find("goal") == std::string::npos);
}

TEST_CASE("report.PlanReport: spheres of known volume; tapering ends are said to be left out",
          "[report][plan]") {
  std::vector<std::shared_ptr<LabelVolume>> labels;
  const std::vector<double> radius = {30, 27, 24};
  for (int p = 0; p < 3; ++p) labels.push_back(sphere(radius[p], patient_cine(p, 3)));
  const Run r = run_report("plan_report_spheres", labels);
  for (int p = 0; p < 3; ++p)
    CHECK(r.report["volumes"][p]["volume_ml"].get<double>() ==
          Approx(4.0 / 3.0 * M_PI * std::pow(radius[p], 3) / 1000.0).epsilon(0.02));
  CHECK(r.report["ed_phase"] == 0);
  CHECK(r.report["es_phase"] == 2);
  CHECK(r.report["ejection_fraction"]["ef_percent"].get<double>() ==
        Approx(100 * (1 - std::pow(24.0 / 30.0, 3))).margin(1.0));
  // The 1 mm slices near the poles shrink fast: slices below 5 % of the largest area are left
  // out, and the warning says so.
  const std::string w = joined(r.report["warnings"]);
  CHECK_THAT(w, Catch::Contains("between neighbouring slices") &&
                    Catch::Contains("below 5 % of the largest"));
  CHECK(r.report["checks"]["ignored_below_mm2"].get<double>() ==
        Approx(0.05 * r.report["checks"]["largest_slice_area_mm2"].get<double>()));
}

TEST_CASE("report.PlanReport: sanity checks become warnings (node, report.json, HTML)",
          "[report][plan]") {
  std::vector<std::shared_ptr<LabelVolume>> labels;
  for (int p = 0; p < 4; ++p) labels.push_back(cylinder(22, 2, 10, patient_cine(p, 4)));
  // Phase 1: one slice twice as large (a leak on one slice: a jump between slices and phases).
  {
    auto big = cylinder(31, 5, 6, patient_cine(1, 4));
    for (std::size_t i = 0; i < big->labels.size(); ++i)
      labels[1]->labels[i] = std::max(labels[1]->labels[i], big->labels[i]);
  }
  // Phase 2: the cavity runs into the image border.
  for (int k = 3; k < 5; ++k)
    for (int i = 0; i < 41; ++i) labels[2]->labels[labels[2]->geom.index(i, 40, k)] = 1;
  // Phase 3: far too large (a 600 ml blob over every slice of a bigger grid).
  labels[3] = cylinder(70, 0, 12, patient_cine(3, 4), 120, 12, 60, 60);
  // An open mesh in the series.
  auto series = std::make_shared<MeshSeries>();
  for (int p = 0; p < 4; ++p) {
    auto m = octahedron(10, p, 4);
    if (p == 1) m->triangles.pop_back();
    series->phases.push_back(m);
    series->trigger_times_ms.push_back(40.0 * p);
  }
  series->nominal_interval_ms = 968;
  const std::string seg =
      R"({"seed":{"patient_mm":[1.5,-2,30],"slice":5,"pixel":[40,41],"method":"auto"},)"
      R"("basal_slice":9,"warnings":["basal slice 9 is not enclosed by myocardium"]})";
  const Run r = run_report("plan_report_warnings", labels, series, seg);
  const std::string w = joined(r.report["warnings"]);
  INFO(w);
  CHECK_THAT(w, Catch::Contains("outside the plausible 20-500 ml in 1 of 4 phases: phase 3"));
  CHECK_THAT(w, Catch::Contains("between neighbouring slices") && Catch::Contains("phase 1"));
  CHECK_THAT(
      w, Catch::Contains("between neighbouring phases") && Catch::Contains("slice 5 phases 0/1"));
  CHECK_THAT(w, Catch::Contains("touches the image border in 1 of 4 phases (phase 2)"));
  CHECK_THAT(w, Catch::Contains("not a closed, oriented 2-manifold in 1 of 4 phases (phase 1)"));
  CHECK_THAT(w, Catch::Contains("segmentation: basal slice 9 is not enclosed by myocardium"));
  // The node warns with each of them, and the HTML lists them.
  CHECK(r.warnings.size() == r.report["warnings"].size());
  for (const auto& x : r.report["warnings"]) {
    std::string esc = x.get<std::string>();
    for (std::size_t at = esc.find('>'); at != std::string::npos; at = esc.find('>', at))
      esc.replace(at, 1, "&gt;");
    CHECK_THAT(r.html, Catch::Contains(esc));
  }
  // Meshes: triangles and checks per phase.
  REQUIRE(r.report["meshes"].size() == 4);
  CHECK(r.report["meshes"][0]["triangles"] == 8);
  CHECK(r.report["meshes"][0]["closed"] == true);
  CHECK(r.report["meshes"][0]["manifold"] == true);
  CHECK(r.report["meshes"][0]["oriented"] == true);
  CHECK(r.report["meshes"][0]["volume_ml"].get<double>() == Approx(4.0 / 3.0 * 1000 / 1000));
  CHECK(r.report["meshes"][1]["closed"] == false);
  CHECK(r.report["meshes"][1]["boundary_edges"] == 3);
  CHECK(r.report["nominal_interval_ms"].get<double>() == 968);
  // The segmentation summary as a table, not JSON.
  CHECK(r.report["segmentation"]["seed"]["slice"] == 5);
  CHECK_THAT(r.html, Catch::Contains("<td>seed.patient_mm</td><td>[1.5, -2, 30]</td>") &&
                         Catch::Contains("<td>seed.method</td><td>auto</td>") &&
                         Catch::Contains("<td>basal_slice</td><td>9</td>"));
  CHECK(r.html.find("<pre>") == std::string::npos);
}

TEST_CASE("report.PlanReport: a single phase has no EF, and says why", "[report][plan]") {
  const Run r = run_report("plan_report_single", {cylinder(22, 2, 10, patient_cine(0, 1))});
  REQUIRE(r.report["volumes"].size() == 1);
  CHECK(r.report["volumes"][0]["volume_ml"].get<double>() > 40);
  CHECK(r.report["ejection_fraction"].is_null());
  CHECK(r.report["ed_phase"].is_null());
  CHECK(r.report["es_phase"].is_null());
  CHECK(r.report["ef_note"] == "EF needs at least two phases");
  CHECK_THAT(r.html, Catch::Contains("EF needs at least two phases"));
  CHECK(r.html.find("0.0 %") == std::string::npos);
}

TEST_CASE("report.PlanReport: truth columns only with a truth, and only the phantom's own",
          "[report][plan]") {
  phantom::PhantomOptions o;
  o.phases = 4;
  const phantom::HeartModel model(o);
  const auto dir = test::temp_dir("plan_report_truth_file");
  {
    std::ofstream f(dir / "truth.json");
    f << model.truth().dump();
  }
  std::vector<std::shared_ptr<LabelVolume>> labels;
  for (int p = 0; p < 4; ++p) {
    CineInfo c;
    c.phase_index = p;
    c.phase_count = 4;
    c.trigger_time_ms = model.trigger_time_ms(p);
    c.manufacturer = "cathflow";
    labels.push_back(cylinder(20 + p, 2, 10, c));
  }
  const Run r = run_report("plan_report_truth", labels, nullptr, "",
                           json{{"truth", (dir / "truth.json").string()}});
  CHECK(r.report["patient"]["source"] == "phantom");
  CHECK_THAT(r.html, Catch::Contains("built-in phantom"));
  REQUIRE(r.report["volumes"].size() == 4);
  for (int p = 0; p < 4; ++p) {
    const json& v = r.report["volumes"][p];
    CHECK(v["truth_ml"].get<double>() == Approx(model.lv_volume_ml(p)));
    CHECK(v["error_percent"].get<double>() ==
          Approx(100 * (v["volume_ml"].get<double>() / model.lv_volume_ml(p) - 1)));
  }
  CHECK(r.report["truth_ejection_fraction"]["ef_percent"].get<double>() > 0);
  CHECK_THAT(r.html, Catch::Contains("truth (ml)"));

  // Patient images never take a truth.json that happens to lie in --out.
  auto rig = test::make_node("report.PlanReport");
  const auto out = test::temp_dir("plan_report_stale_truth");
  {
    std::ofstream f(out / "truth.json");
    f << model.truth().dump();
  }
  rig.ctx->out_dir_ = out;
  for (int p = 0; p < 4; ++p) {
    rig.ctx->set<LabelVolume>(
        "labels", std::shared_ptr<const LabelVolume>(cylinder(20 + p, 2, 10, patient_cine(p, 4))),
        static_cast<std::uint64_t>(p));
    rig.fire();
  }
  rig.node->finish(*rig.ctx);
  const json pr = json::parse(test::read_text(out / "report.json"));
  CHECK(pr["truth"].is_null());
  CHECK(!pr["volumes"][0].contains("truth_ml"));
  CHECK(test::read_text(out / "report.html").find("truth") == std::string::npos);

  // The phantom's images do take the truth.json in --out.
  auto ph = test::make_node("report.PlanReport");
  ph.ctx->out_dir_ = out;
  for (std::size_t p = 0; p < labels.size(); ++p) {
    ph.ctx->set<LabelVolume>("labels", std::shared_ptr<const LabelVolume>(labels[p]), p);
    ph.fire();
  }
  ph.node->finish(*ph.ctx);
  const json pj = json::parse(test::read_text(out / "report.json"));
  CHECK(pj["volumes"][0].contains("truth_ml"));
}

TEST_CASE("report.PlanReport: mesh checks find open, non-manifold and misoriented meshes",
          "[report][plan]") {
  auto m = octahedron(5, 0, 1);
  const auto ok = report::check_mesh(*m);
  CHECK((ok.closed && ok.manifold && ok.oriented));
  Mesh flipped = *m;
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  const auto f = report::check_mesh(flipped);
  CHECK(f.closed);
  CHECK(!f.oriented);
  // Two octahedra sharing one vertex: closed, but not vertex-manifold.
  Mesh two = *m;
  const auto base = static_cast<std::uint32_t>(two.vertices.size());
  for (const auto& v : m->vertices) two.vertices.push_back(v + Vec3{10, 0, 0});
  for (auto t : m->triangles) {
    for (auto& i : t) i = i == 1 ? 0 : i + base;  // vertex 1 of the copy is vertex 0 of the first
    two.triangles.push_back(t);
  }
  const auto s = report::check_mesh(two);
  CHECK(s.closed);
  CHECK(s.nonmanifold_vertices == 1);
  CHECK(!s.manifold);
}
