// The procedure report: R-peak matching, phase agreement, volumes/EF and goals against the
// phantom's truth, the files it writes (atomic, PNGs that decode, HTML with embedded images), and
// the report.ProcedureReport node fed through its latest inputs.
#include "nodes/report/procedure_report.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "core/phantom/phantom_model.hpp"
#include "core/types/mesh.hpp"
#include "core/types/volume.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using report::json;

namespace {

RPeak peak(double t_s, double latency_s = 0.1) {
  RPeak p;
  p.time_ns = static_cast<std::int64_t>(t_s * 1e9);
  p.decision_time_ns = static_cast<std::int64_t>((t_s + latency_s) * 1e9);
  return p;
}

// MeshMetrics-like JSON for one phase of a path whose volume is `scale` times the truth.
json metrics(const phantom::HeartModel& h, int phase, double scale, double triangles,
             double mean_mm) {
  json j;
  j["phase"] = phase;
  j["phase_count"] = h.phase_count();
  j["trigger_time_ms"] = h.trigger_time_ms(phase);
  j["triangles"] = triangles;
  j["volume_ml"] = h.lv_volume_ml(phase) * scale;
  j["closed"] = true;
  j["manifold"] = true;
  j["self_intersecting"] = false;
  j["min_angle_deg"] = 30.5;
  j["truth"] = json{{"mean_mm", mean_mm}, {"max_mm", 4 * mean_mm}};
  return j;
}

report::ReportInputs phantom_inputs(double delaunay_scale) {
  phantom::PhantomOptions o;
  o.phases = 20;
  const phantom::HeartModel h(o);
  report::ReportInputs in;
  in.truth = h.truth();
  in.paths = {{"delaunay", "adaptive Delaunay", {}},
              {"marching_cubes", "marching cubes + decimation", {}}};
  for (int i = 0; i < 20; ++i) {
    in.paths[0].phases[i] = metrics(h, i, delaunay_scale, 1500, 0.3);
    in.paths[1].phases[i] = metrics(h, i, 0.99, 15000, 0.35);
  }
  in.overlay_path = "delaunay";
  return in;
}

}  // namespace

TEST_CASE("R-peak figures: matches within the window, misses and false detections") {
  std::vector<RPeak> truth, det;
  for (int i = 0; i < 100; ++i) truth.push_back(peak(i * 0.857));
  for (int i = 0; i < 100; ++i)
    if (i != 40) det.push_back(peak(i * 0.857 + 0.01, 0.12 + 0.001 * i));  // one beat missed
  det.push_back(peak(50.3));                                               // a false one
  const json r = report::rpeak_figures(det, truth, 0.150);
  REQUIRE(r["tp"] == 99);
  REQUIRE(r["fn"] == 1);
  REQUIRE(r["fp"] == 1);
  REQUIRE(r["sensitivity_percent"].get<double>() == Approx(99.0));
  REQUIRE(r["positive_predictivity_percent"].get<double>() == Approx(99.0));
  REQUIRE(r["decision_latency_ms"]["p95"].get<double>() > 120);
  REQUIRE(r["decision_latency_ms"]["p95"].get<double>() < 230);
  // A detection outside the window does not match.
  const json off = report::rpeak_figures({peak(0.2)}, {peak(0.0)}, 0.150);
  REQUIRE(off["tp"] == 0);
  REQUIRE(report::rpeak_figures(det, {}, 0.15).is_null());
}

TEST_CASE("cardiac-phase agreement counts frames after the first two true beats, cyclically") {
  std::map<std::int64_t, CardiacPhase> computed, truth;
  for (int f = 0; f < 300; ++f) {
    CardiacPhase t;
    t.phase_count = 20;
    t.phase_index = f % 20;
    CardiacPhase c = t;
    if (f == 100) c.phase_index = (t.phase_index + 1) % 20;   // off by one
    if (f == 200) c.phase_index = (t.phase_index + 10) % 20;  // wrong
    if (f == 5) c.phase_index = 7;                            // before the third beat: ignored
    const std::int64_t ts = static_cast<std::int64_t>(f * 1e9 / 30);
    computed[ts] = c;
    truth[ts] = t;
  }
  const json j = report::phase_agreement(computed, truth, {peak(0.1), peak(0.96), peak(1.8)});
  const int expected_frames = 300 - 54;  // frames at t >= 1.8 s: f >= 54
  REQUIRE(j["frames"] == expected_frames);
  REQUIRE(j["exact"] == expected_frames - 2);
  REQUIRE(j["within_one_phase"] == expected_frames - 1);
}

TEST_CASE("volumes, ejection fraction and goals are judged against the phantom's truth") {
  auto in = phantom_inputs(1.01);
  json r = report::build_report(in);
  REQUIRE(r["format"] == "cathflow-procedure-report");
  REQUIRE(r["volumes"].size() == 20);
  REQUIRE(r["volumes"][0]["delaunay_error_percent"].get<double>() == Approx(1.0).margin(1e-3));
  const double truth_ef = r["ejection_fraction"]["truth"]["ef_percent"].get<double>();
  REQUIRE(r["ejection_fraction"]["delaunay"]["ef_percent"].get<double>() ==
          Approx(truth_ef).margin(1e-2));
  REQUIRE(r["surfaces"]["delaunay"]["triangles_vs_marching_cubes_percent"].get<double>() ==
          Approx(10.0));
  REQUIRE(r["all_goals_met"] == true);
  // A path 8 % too large fails its volume goal, and the report says so.
  in = phantom_inputs(1.08);
  r = report::build_report(in);
  REQUIRE(r["all_goals_met"] == false);
  bool found = false;
  for (const auto& g : r["goals"])
    if (g["id"] == "delaunay.volume_error") {
      found = true;
      REQUIRE(g["pass"] == false);
      REQUIRE(g["value"].get<double>() == Approx(8.0).margin(0.01));
    }
  REQUIRE(found);
}

TEST_CASE("write_report writes report.json, report.html with embedded PNGs, and plots") {
  const auto dir = test::temp_dir("procedure_report_files");
  auto in = phantom_inputs(1.0);
  report::Figure f;
  f.id = "fig_test";
  f.caption = "a test figure";
  f.image.width = 64;
  f.image.height = 32;
  f.image.channels = 4;
  f.image.pixels.assign(64 * 32 * 4, 200);
  in.figures.push_back(f);
  const json r = report::build_report(in);
  const auto files = report::write_report(dir, in, r);
  REQUIRE(std::filesystem::exists(dir / "report.json"));
  REQUIRE(json::parse(test::read_text(dir / "report.json")) == r);
  const std::string html = test::read_text(dir / "report.html");
  REQUIRE_THAT(html, Catch::Contains("data:image/png;base64,") &&
                         Catch::Contains("a test figure") && Catch::Contains("Goals"));
  for (const char* png : {"volume_curve.png", "surfaces.png", "fig_test.png"}) {
    const cv::Mat m = cv::imread((dir / "report_files" / png).string());
    REQUIRE_FALSE(m.empty());
    // Not blank: the plot has dark (text, lines) and light (background) pixels.
    double lo = 0, hi = 0;
    cv::minMaxLoc(m.reshape(1), &lo, &hi);
    if (std::string(png) != "fig_test.png") REQUIRE(hi - lo > 100);
  }
  // No temporary files left behind.
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    REQUIRE(e.path().filename().string().find(".tmp") == std::string::npos);
}

TEST_CASE("report.ProcedureReport takes each new message once and writes the report at finish") {
  const auto dir = test::temp_dir("procedure_report_node");
  phantom::PhantomOptions o;
  o.phases = 20;
  const phantom::HeartModel h(o);
  {
    std::ofstream t(dir / "truth.json");
    t << h.truth().dump(2);
  }
  auto t = test::make_node("report.ProcedureReport", json{{"captions", "fig_a: the caption"}});
  t.ctx->out_dir_ = dir;
  for (int i = 0; i < 20; ++i) {
    t.ctx->set<std::string>("delaunay_metrics", std::make_shared<const std::string>(
                                                    metrics(h, i, 1.0, 1200, 0.25).dump()));
    t.fire();
    t.fire();  // the same message held again (latest input): taken once
  }
  for (int i = 0; i < 12; ++i) {
    t.ctx->set<RPeak>("rpeaks_truth", std::make_shared<const RPeak>(peak(i * 0.857)));
    t.fire();
    t.ctx->set<RPeak>("rpeaks", std::make_shared<const RPeak>(peak(i * 0.857 + 0.02)));
    t.fire();
  }
  t.ctx->set<double>("registration_rms_mm", std::make_shared<const double>(0.8));
  Image2D img;
  img.width = img.height = 16;
  img.channels = 4;
  img.pixels.assign(16 * 16 * 4, 90);
  Message fig = make_message<Image2D>(std::make_shared<const Image2D>(img));
  fig.source = "fig_a";
  t.ctx->set_input("figure_2", fig);
  t.fire();
  Message fig2 = make_message<Image2D>(std::make_shared<const Image2D>(img));
  fig2.source = "fig_a";
  t.ctx->set_input("figure_2", fig2);  // a newer image on the same input replaces the first
  t.fire();
  t.node->finish(*t.ctx);
  const json r = json::parse(test::read_text(dir / "report.json"));
  REQUIRE(r["volumes"].size() == 20);
  REQUIRE(r["surfaces"]["delaunay"]["meshes"] == 20);
  REQUIRE(r["rpeaks"]["tp"] == 12);
  REQUIRE(r["rpeaks"]["detected"] == 12);
  REQUIRE(r["registration"]["fiducial_rms_mm"].get<double>() == Approx(0.8));
  REQUIRE(r["figures"].size() == 1);
  REQUIRE(r["figures"][0]["caption"] == "the caption");
  REQUIRE(std::filesystem::exists(dir / "report_files" / "fig_a.png"));
}

TEST_CASE("report.ProcedureReport refuses malformed metrics and captions, naming them") {
  REQUIRE_THROWS_WITH(test::make_node("report.ProcedureReport", json{{"captions", "no colon"}}),
                      Catch::Contains("param 'captions'") && Catch::Contains("no colon"));
  auto t = test::make_node("report.ProcedureReport");
  Message m = make_message<std::string>(std::make_shared<const std::string>("{\"x\": 1}"));
  m.source = "metrics_dl";
  t.ctx->set_input("delaunay_metrics", m);
  REQUIRE_THROWS_WITH(t.fire(), Catch::Contains("delaunay_metrics") &&
                                    Catch::Contains("metrics_dl") && Catch::Contains("volume_ml"));
}

TEST_CASE(
    "report.ProcedureReport: tables not JSON, an ECG strip with the R-peaks, the patient "
    "header, and the overlay's path from the series it got") {
  const auto dir = test::temp_dir("procedure_report_tables");
  phantom::PhantomOptions o;
  o.phases = 20;
  const phantom::HeartModel h(o);
  auto t = test::make_node("report.ProcedureReport",
                           json{{"overlay_path", "delaunay"}, {"ecg_strip_s", 3}});
  t.ctx->out_dir_ = dir;
  // Two paths with different triangle counts; the overlay got the serial-section meshes.
  auto series = std::make_shared<MeshSeries>();
  for (int i = 0; i < 20; ++i) {
    t.ctx->set<std::string>("delaunay_metrics", std::make_shared<const std::string>(
                                                    metrics(h, i, 1.0, 1200, 0.25).dump()));
    t.fire();
    t.ctx->set<std::string>("serial_metrics", std::make_shared<const std::string>(
                                                  metrics(h, i, 1.0, 3000 + i, 0.4).dump()));
    t.fire();
    auto m = std::make_shared<Mesh>();
    m->triangles.resize(static_cast<std::size_t>(3000 + i));
    series->phases.push_back(m);
  }
  t.ctx->set<MeshSeries>("overlay_series", series);
  t.fire();
  // Patient images: the header names the patient exactly as the DICOM does.
  auto vol = std::make_shared<Volume>();
  vol->cine.patient_name = "SCD0000101";
  vol->cine.patient_id = "SCD0000101";
  vol->cine.study_date = "20120000";
  vol->cine.series_description = "CINE^SAX";
  vol->cine.manufacturer = "GE MEDICAL SYSTEMS";
  t.ctx->set<Volume>("cine", std::shared_ptr<const Volume>(vol));
  t.fire();
  // 5 s of ECG at 250 Hz in blocks of 0.5 s; only the first 3 s are drawn.
  for (int b = 0; b < 10; ++b) {
    auto e = std::make_shared<EcgSamples>();
    e->sample_rate_hz = 250;
    e->t0_ns = static_cast<std::int64_t>(b * 0.5e9);
    e->leads = {"MLII"};
    e->samples.resize(1);
    for (int i = 0; i < 125; ++i)
      e->samples[0].push_back(static_cast<float>(std::sin(0.05 * (b * 125 + i))));
    t.ctx->set<EcgSamples>("ecg", std::shared_ptr<const EcgSamples>(e));
    t.fire();
  }
  for (int i = 0; i < 5; ++i) {
    t.ctx->set<RPeak>("rpeaks", std::make_shared<const RPeak>(peak(0.2 + i * 0.8)));
    t.fire();
  }
  t.ctx->set<double>("registration_rms_mm", std::make_shared<const double>(0.8));
  t.fire();
  t.node->finish(*t.ctx);
  const json r = json::parse(test::read_text(dir / "report.json"));
  CHECK(r["overlay_mesh_path"] == "serial_sections");
  CHECK(r["patient"]["name"] == "SCD0000101");
  CHECK(r["patient"]["source"] == "DICOM");
  CHECK(r["ecg"]["samples_shown"] == 750);
  CHECK(r["ecg"]["lead"] == "MLII");
  const std::string html = test::read_text(dir / "report.html");
  CHECK(html.find("<pre>") == std::string::npos);
  CHECK_THAT(html, Catch::Contains("patient data") && Catch::Contains("SCD0000101") &&
                       Catch::Contains("20120000") && Catch::Contains("CINE^SAX"));
  CHECK_THAT(html, Catch::Contains("feeding the overlay: <b>serial_sections</b>"));
  CHECK_THAT(html, Catch::Contains("<td>fiducial_rms_mm</td><td>0.800</td>"));
  CHECK_THAT(html, Catch::Contains("<td>detected</td><td>5</td>"));
  // The strip: 3 s shown, the 4 R-peaks within them circled.
  std::size_t circles = 0;
  for (std::size_t at = html.find("class=\"rpeak\""); at != std::string::npos;
       at = html.find("class=\"rpeak\"", at + 1))
    ++circles;
  CHECK(circles == 4);
  CHECK_THAT(html, Catch::Contains("ECG MLII (mV), 4 detected R-peaks"));
}
