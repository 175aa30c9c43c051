// tests/nodes/devices/xray_synthetic_test.cpp — devices.XraySynthetic and its simulator:
// closed-form chords against ray marching through the phantom's tissue map, the true cardiac clock
// against devices.EcgSynthetic's true R-peaks, the catheter tip inside the LV and bright at its
// projected position, the quantum noise level against Poisson statistics, 8-bit frames, bad
// projections.
#include "nodes/devices/xray_synthetic.hpp"

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/graph/executor.hpp"
#include "core/graph/graph.hpp"
#include "core/types/geometry.hpp"
#include "core/types/image.hpp"
#include "core/types/signals.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::devices;

namespace {

// An AP view of the phantom: source 800 mm posterior of the heart, detector 400 mm anterior,
// u = patient left (+x), v = towards the feet (-z), `px` mm pixels, n x n.
Projection ap_projection(const phantom::HeartModel& heart, int n = 160, double px = 1.2) {
  const Vec3 iso = heart.to_patient({12, 0, 29});
  const Vec3 src = iso + Vec3{0, 800, 0};
  const double f = 1200 / px, c = (n - 1) / 2.0;
  const double R[3][3] = {{1, 0, 0}, {0, 0, -1}, {0, -1, 0}};
  Projection p;
  p.from = "patient";
  p.width = p.height = n;
  p.pixel_spacing = {px, px};
  p.principal_point = {c, c};
  p.source_to_image_mm = 1200;
  p.source_to_isocentre_mm = 800;
  const double K[3][3] = {{f, 0, c}, {0, f, c}, {0, 0, 1}};
  for (int r = 0; r < 3; ++r) {
    double t = 0;
    double row[3] = {0, 0, 0};
    for (int k = 0; k < 3; ++k) {
      for (int j = 0; j < 3; ++j) row[j] += K[r][k] * R[k][j];
    }
    for (int j = 0; j < 3; ++j) t -= row[j] * src[j];
    for (int j = 0; j < 3; ++j) p.P[r * 4 + j] = row[j];
    p.P[r * 4 + 3] = t;
  }
  return p;
}

XraySimConfig quiet_config() {
  XraySimConfig c;
  c.noise = false;
  return c;
}

}  // namespace

TEST_CASE("xray synthetic: closed-form chords match ray marching through the tissue map") {
  const XraySimulator sim(quiet_config());
  const auto& heart = sim.heart();
  const Projection p = ap_projection(heart);
  const RayGeometry g = RayGeometry::of(p);
  int heart_rays = 0;
  for (int phase : {0, 7, 13}) {
    for (int k = 0; k < 25; ++k) {
      const double u = 20 + (k % 5) * 30 + 0.37, v = 20 + (k / 5) * 30 + 0.61;
      const auto l = sim.chords_mm(g, phase, u, v);
      // March from the source along the ray in 0.05 mm steps over 1600 mm.
      const Vec3 d = normalized(g.du * u + g.dv * v + g.d0);
      std::array<double, 6> m{};  // air, body, lv blood, lv wall, rv blood, rv wall
      const double step = 0.05;
      for (double s = step / 2; s < 1600; s += step)
        m[static_cast<int>(heart.tissue(phase, g.source + d * s))] += step;
      const double body_total = m[1] + m[2] + m[3] + m[4] + m[5];
      CHECK(l[0] == Approx(body_total).margin(0.2));
      CHECK(l[1] == Approx(m[2]).margin(0.2));
      CHECK(l[2] == Approx(m[3]).margin(0.2));
      CHECK(l[3] == Approx(m[4]).margin(0.2));
      CHECK(l[4] == Approx(m[5]).margin(0.2));
      heart_rays += (m[2] + m[4]) > 1;
    }
  }
  CHECK(heart_rays >= 10);  // the grid does cross the blood pools
}

TEST_CASE("xray synthetic: the true phase follows devices.EcgSynthetic with the same seed") {
  const json params = {{"heart_rate_bpm", 72}, {"hrv_std_s", 0.03}, {"seed", 7},
                       {"duration_s", 20},     {"start_s", 1.5},    {"ectopic_rate", 0.1}};
  auto ecg = test::make_node("devices.EcgSynthetic", params);
  while (ecg.node->generate(*ecg.ctx)) {
  }
  const auto truth = ecg.ctx->out<RPeak>("truth");
  REQUIRE(truth.size() > 15);

  EcgSynConfig e;
  e.heart_rate_bpm = 72;
  e.hrv_std_s = 0.03;
  e.seed = 7;
  e.ectopic_rate = 0.1;
  std::vector<double> trig;
  for (int i = 0; i < 20; ++i) trig.push_back(50.0 * i);
  TrueCardiacClock clock(e, 1.5, trig, 1000);
  (void)clock.at(21.0);
  const auto r = clock.r_times();
  REQUIRE(r.size() >= truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i)
    CHECK(r[i] == Approx(truth[i]->time_ns * 1e-9).margin(1e-6));

  // The phase rule: right after an R-peak phase 0, half-way through the beat the middle phase.
  const double r5 = r[5], rr = r[6] - r[5];
  CHECK(clock.at(r5 + 0.001).phase == 0);
  CHECK(clock.at(r5 + rr * 0.5 + 0.001).phase == 10);
  CHECK(clock.at(r5 + rr * 0.999).phase == 19);
  CHECK(clock.at(r5 + rr * 0.25).cycle_fraction == Approx(0.25).margin(1e-9));
}

TEST_CASE("xray synthetic: the catheter tip stays in the LV blood pool and shows at its pixel") {
  XraySimConfig c = quiet_config();
  c.catheter_period_s = 4;
  const XraySimulator sim(c);
  const auto& heart = sim.heart();
  for (double t = 0; t < 4; t += 0.05)
    for (int phase = 0; phase < heart.phase_count(); phase += 3)
      REQUIRE(heart.in_lv_blood(phase, sim.tip_at(t)));
  // The wire starts at the tip and leaves the heart.
  const auto wire = sim.wire_at(1.0);
  REQUIRE(wire.size() > 100);
  CHECK(norm(wire.front() - sim.tip_at(1.0)) < 1e-9);
  CHECK(heart.tissue(0, wire.back()) != phantom::Tissue::LvBlood);

  const Projection p = ap_projection(heart);
  for (double t : {0.3, 1.7, 2.9}) {
    XrayTruth truth;
    const XrayFrame f = sim.render(p, 4, t, 0, &truth);
    REQUIRE(truth.tip_in_image);
    const int x = static_cast<int>(std::lround(truth.tip_px[0]));
    const int y = static_cast<int>(std::lround(truth.tip_px[1]));
    // Brighter than the ring 8-10 px around it (tip electrode plus wire on the anatomy).
    double ring = 0;
    int n = 0;
    for (int dy = -10; dy <= 10; ++dy)
      for (int dx = -10; dx <= 10; ++dx) {
        const double rr = std::hypot(dx, dy);
        if (rr >= 8 && rr <= 10) ring += f.at(x + dx, y + dy), ++n;
      }
    ring /= n;
    CHECK(f.at(x, y) > ring + 4000);
    // The same as the projection of the 3-D tip by the Projection type itself.
    const auto uv = p.project(truth.tip);
    CHECK(uv[0] == Approx(truth.tip_px[0]));
    // The tip's line integral includes the electrode: ~ 2 r mu.
    const double with = sim.line_integral(p, 4, x, y, t, true);
    const double without = sim.line_integral(p, 4, x, y, t, false);
    CHECK(with - without > 1.5 * c.tip_radius_mm * c.tip_mu_per_mm);
  }
}

TEST_CASE("xray synthetic: the heart is a faint shadow that changes with the phase") {
  const XraySimulator sim(quiet_config());
  const Projection p = ap_projection(sim.heart());
  XraySimConfig nc = quiet_config();
  nc.catheter = false;
  const XraySimulator plain(nc);
  const XrayFrame ed = plain.render(p, 0, 0, 0);
  const XrayFrame es = plain.render(p, 8, 0, 0);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < ed.pixels.size(); ++i)
    differ += std::abs(static_cast<int>(ed.pixels[i]) - static_cast<int>(es.pixels[i])) > 100;
  CHECK(differ > 500);  // the blood pools shrink in systole
  // Faint: the heart's excess attenuation is under 0.5 of a body line integral of ~4-5.
  const auto g = RayGeometry::of(p);
  double max_extra = 0;
  for (int v = 0; v < p.height; v += 4)
    for (int u = 0; u < p.width; u += 4) {
      const auto l = plain.chords_mm(g, 0, u, v);
      max_extra = std::max(max_extra, 0.003 * (l[1] + l[3]) + 0.001 * (l[2] + l[4]));
    }
  CHECK(max_extra > 0.1);
  CHECK(max_extra < 0.5);
}

TEST_CASE("xray synthetic: quantum noise has Poisson statistics at the set dose") {
  for (double dose : {2000.0, 50000.0}) {
    XraySimConfig c;
    c.catheter = false;
    c.photons_per_pixel = dose;
    c.window_min = 0;
    c.window_max = 8;
    const XraySimulator noisy(c);
    c.noise = false;
    const XraySimulator clean(c);
    const Projection p = ap_projection(clean.heart());
    const XrayFrame a = noisy.render(p, 0, 0, 3);
    const XrayFrame b = clean.render(p, 0, 0, 3);
    const XrayFrame a2 = noisy.render(p, 0, 0, 3);
    CHECK(a.pixels == a2.pixels);  // deterministic per seed and frame
    // Residual in line-integral units over body pixels vs the expected 1/sqrt(lambda).
    const double unit = 8.0 / 65535;
    double ratio_sum = 0;
    int n = 0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i) {
      const double ab = b.pixels[i] * unit;
      if (ab < 3 || ab > 6) continue;
      const double lambda = dose * std::exp(-ab);
      const double z = (a.pixels[i] * unit - ab) * std::sqrt(lambda);
      ratio_sum += z * z;
      ++n;
    }
    REQUIRE(n > 1000);
    const double var = ratio_sum / n;  // ~1 for Poisson counting noise
    INFO("dose " << dose << ": normalised variance " << var << " over " << n << " pixels");
    CHECK(var == Approx(1.0).margin(0.15));
  }
}

TEST_CASE("xray synthetic node: frames, truth outputs, 8 bits and errors") {
  auto n = test::make_node("devices.XraySynthetic",
                           {{"bits", "8"}, {"ecg_heart_rate_bpm", 60}, {"ecg_hrv_std_s", 0}});
  const XraySimulator ref(quiet_config());
  auto proj = std::make_shared<const Projection>(ap_projection(ref.heart(), 96, 2.0));
  n.ctx->set_input("projection", test::message_of<Projection>(proj, 0));
  for (int k = 0; k < 5; ++k) {
    n.ctx->set_input("clock",
                     test::message_of<std::int64_t>(std::make_shared<const std::int64_t>(k),
                                                    static_cast<std::int64_t>(k * 1e9 / 30), k));
    n.fire();
  }
  const auto frames = n.ctx->out<XrayFrame>("frame");
  REQUIRE(frames.size() == 5);
  CHECK(frames[0]->width == 96);
  CHECK(frames[0]->height == 96);
  CHECK(frames[0]->bits == 8);
  CHECK(frames[3]->frame_number == 3);
  CHECK(frames[3]->timestamp_ns == static_cast<std::int64_t>(3 * 1e9 / 30));
  for (const auto& f : frames)
    for (auto v : f->pixels) REQUIRE(v <= 255);
  const auto phases = n.ctx->out<CardiacPhase>("true_phase");
  REQUIRE(phases.size() == 5);
  CHECK(phases[4]->phase_count == 20);
  const auto tips = n.ctx->out<Pose>("tip");
  REQUIRE(tips.size() == 5);
  CHECK(tips[0]->transform.to == "patient");
  const auto truth = n.ctx->out<std::string>("truth");
  REQUIRE(truth.size() == 5);
  const auto j = nlohmann::json::parse(*truth[2]);
  CHECK(j["frame"] == 2);
  CHECK(j["phase"] == phases[2]->phase_index);
  CHECK(j["tip_mm"][0].get<double>() == Approx(tips[2]->transform.matrix(0, 3)));
  const auto uv = proj->project(Vec3{j["tip_mm"][0], j["tip_mm"][1], j["tip_mm"][2]});
  CHECK(j["tip_px"][0].get<double>() == Approx(uv[0]));

  // A projection from another frame is a clear error naming both frames.
  Projection other = *proj;
  other.from = "carm";
  n.ctx->set_input("projection",
                   test::message_of<Projection>(std::make_shared<const Projection>(other), 0));
  CHECK_THROWS_WITH(n.fire(), Catch::Contains("'carm'") && Catch::Contains("'patient'"));
  // A singular projection matrix is a clear error.
  Projection bad = *proj;
  for (int i = 0; i < 3; ++i) bad.P[i] = 0;
  n.ctx->set_input("projection",
                   test::message_of<Projection>(std::make_shared<const Projection>(bad), 0));
  CHECK_THROWS_WITH(n.fire(), Catch::Contains("singular"));
  // Bad params at configure: window inverted.
  CHECK_THROWS_WITH(
      test::make_node("devices.XraySynthetic", {{"window_min", 5.0}, {"window_max", 4.0}}),
      Catch::Contains("window_max"));
}

// Hidden: writes docs/figures/xray_synthetic.png (run `nodes_devices_tests "[.figure]"`): two
// frames (end-diastole, end-systole) of the synthetic procedure through registration's C-arm
// projection at LAO 30 / cranial 15, side by side.
TEST_CASE("xray synthetic: documentation figure", "[.figure]") {
  auto carm = test::make_node("registration.CArmProjection", {{"frame", "carm"},
                                                              {"primary_angle", 30.0},
                                                              {"secondary_angle", 15.0},
                                                              {"width", 384},
                                                              {"height", 384},
                                                              {"pixel_spacing_u", 0.55},
                                                              {"pixel_spacing_v", 0.55}});
  carm.node->generate(*carm.ctx);
  XraySimConfig c;
  c.bits = 8;
  const XraySimulator sim(c);
  // The patient placed with the heart at the isocentre (what the registration chain gives).
  Transform patient_to_carm;
  patient_to_carm.matrix = Mat4::translation(-sim.heart().to_patient({12, 0, 29}));
  patient_to_carm.from = "patient";
  patient_to_carm.to = "carm";
  const auto proj = std::make_shared<const Projection>(
      compose(patient_to_carm, *carm.ctx->out<Projection>("projection").at(0)));
  cv::Mat both(proj->height, 2 * proj->width, CV_8UC1);
  int k = 0;
  for (int phase : {0, 8}) {
    const XrayFrame f = sim.render(*proj, phase, 1.2, 7);
    for (int y = 0; y < f.height; ++y)
      for (int x = 0; x < f.width; ++x)
        both.at<std::uint8_t>(y, x + k * f.width) = static_cast<std::uint8_t>(f.at(x, y));
    ++k;
  }
  const auto out = test::source_dir() / "docs" / "figures" / "xray_synthetic.png";
  std::filesystem::create_directories(out.parent_path());
  REQUIRE(cv::imwrite(out.string(), both));
}

TEST_CASE("xray synthetic through the executor: batch N frames, realtime live run paced") {
  for (const bool live : {false, true}) {
    Graph g;
    g.add_node("clock", "devices.FrameClock", json{{"rate_hz", 30}, {"count", 15}});
    g.add_node("carm", "registration.CArmProjection",
               json{{"frame", "patient"},
                    {"width", 32},
                    {"height", 32},
                    {"pixel_spacing_u", 8.0},
                    {"pixel_spacing_v", 8.0}});
    g.add_node("xray", "devices.XraySynthetic");
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("clock.tick", "xray.clock");
    g.add_link("carm.projection", "xray.projection");
    g.add_link("xray.frame", "sink.in");
    RunOptions o;
    o.live = live;
    const auto t0 = std::chrono::steady_clock::now();
    const RunResult r = run_graph(g, o);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    INFO(r.message);
    REQUIRE(r.status == RunStatus::Ok);
    CHECK(r.node("sink")->messages_in == 15);
    // 15 frames at 30 frames/s: the last is due at 0.467 s of run time.
    if (live) CHECK(s >= 0.45);
    WARN((live ? "realtime live" : "batch") << " run of 15 frames took " << s << " s");
  }
}
