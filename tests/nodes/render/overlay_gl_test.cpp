// render.Overlay and its renderer: the GL silhouette against the CPU projection of the vertices
// (the registration node's Projection), golden images per mode, the phase drawn is the phase
// given, window/level, one upload per series, stale warnings, and input errors.
#include <catch2/catch.hpp>
#include <thread>

#include "core/graph/executor.hpp"
#include "core/types/signals.hpp"
#include "nodes/render/gl.hpp"
#include "nodes/render/overlay.hpp"
#include "render_support.hpp"

using namespace cathflow;
using namespace cathflow::render;
using cathflow::test::carm_projection;
using cathflow::test::warning_pixels;

namespace {

const json kOblique = {{"primary_angle", 32.0},
                       {"secondary_angle", -14.0},
                       {"width", 320},
                       {"height", 240},
                       {"pixel_spacing_u", 1.3},
                       {"pixel_spacing_v", 1.1},
                       {"principal_point_u", 150.3},
                       {"principal_point_v", 131.7}};

struct Gl {
  OffscreenContext ctx;
  std::unique_ptr<OffscreenContext::Current> cur = std::make_unique<OffscreenContext::Current>(ctx);
  ~Gl() { cur.reset(); }
};

// Drives render.Overlay through the harness.
struct OverlayRun {
  test::NodeUnderTest n;
  explicit OverlayRun(json params) : n(test::make_node("render.Overlay", std::move(params))) {}
  std::shared_ptr<const Image2D> frame(std::shared_ptr<const XrayFrame> f, CardiacPhase ph,
                                       std::int64_t t_ns, std::uint64_t seq) {
    n.ctx->set_input("frame", test::message_of(f, t_ns, seq));
    ph.frame_time_ns = t_ns;
    n.ctx->set_input("phase",
                     test::message_of(std::make_shared<const CardiacPhase>(ph), t_ns, seq));
    n.fire();
    auto out = n.ctx->out<Image2D>("image");
    REQUIRE(!out.empty());
    return out.back();
  }
};

CardiacPhase phase_of(int k, int n, bool stale = false) {
  CardiacPhase p;
  p.phase_index = k;
  p.phase_count = n;
  p.cycle_fraction = static_cast<double>(k) / n;
  p.stale = stale;
  return p;
}

std::shared_ptr<const XrayFrame> black(int w, int h) {
  auto f = std::make_shared<XrayFrame>();
  f->width = w;
  f->height = h;
  f->pixels.assign(static_cast<std::size_t>(w) * h, 0);
  return f;
}

}  // namespace

TEST_CASE("render: projection_to_clip puts projected vertices at the registration's pixels") {
  const Projection p = carm_projection(kOblique);
  const auto m = projection_to_clip(p, 100, 2000);
  for (const Vec3 x : {Vec3{0, 0, 0}, Vec3{40, -30, 25}, Vec3{-55, 10, -60}}) {
    const auto uv = p.project(x);
    double c[4];
    for (int r = 0; r < 4; ++r)
      c[r] = m[0 * 4 + r] * x.x + m[1 * 4 + r] * x.y + m[2 * 4 + r] * x.z + m[3 * 4 + r];
    // window coordinates of the GL pixel grid, bottom-up
    const double wx = (c[0] / c[3] + 1) / 2 * p.width, wy = (c[1] / c[3] + 1) / 2 * p.height;
    CHECK(wx - 0.5 == Approx(uv[0]).margin(1e-3));
    CHECK(p.height - 0.5 - wy == Approx(uv[1]).margin(1e-3));
    CHECK(std::abs(c[2] / c[3]) < 1.0);
  }
  const Vec3 s = projection_centre(p);
  double w = 0;
  p.project(s + Vec3{1e-3, 0, 0}, &w);
  CHECK(std::abs(w) < 1e-2);
}

TEST_CASE("render: the GL silhouette matches the CPU projection of the vertices within 1 px") {
  Gl gl;
  const Projection p = carm_projection(kOblique);
  auto series = std::make_shared<MeshSeries>();
  const Mesh mesh = test::ellipsoid({18, -12, 25}, {42, 27, 33}, 64, 32);
  series->phases.push_back(std::make_shared<const Mesh>(mesh));
  OverlayRenderer r;
  r.set_series(series);
  const Image2D gpu = r.render_mask(p, 0, p.width, p.height);
  const auto cpu = test::cpu_mask(mesh, p, p.width, p.height);
  int inside = 0, boundary = 0, mismatched = 0, far_mismatch = 0;
  for (int v = 0; v < p.height; ++v)
    for (int u = 0; u < p.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * p.width + u;
      inside += cpu[i] != 0;
      const bool nb = test::near_boundary(cpu, p.width, p.height, u, v);
      boundary += nb && cpu[i];
      if ((gpu.pixels[i] != 0) != (cpu[i] != 0)) {
        ++mismatched;
        if (!nb) ++far_mismatch;
      }
    }
  INFO("inside " << inside << ", boundary " << boundary << ", mismatched " << mismatched);
  REQUIRE(inside > 3000);
  CHECK(far_mismatch == 0);  // every difference is within 1 px of the CPU silhouette's edge
  // A half-pixel shift would differ along a good part of the boundary; ties only allow a few.
  CHECK(mismatched <= boundary / 50 + 2);
  // Extremes of the projected vertices against the rendered mask's bounding box.
  double umin = 1e9, umax = -1e9, vmin = 1e9, vmax = -1e9;
  for (const auto& x : mesh.vertices) {
    const auto uv = p.project(x);
    umin = std::min(umin, uv[0]);
    umax = std::max(umax, uv[0]);
    vmin = std::min(vmin, uv[1]);
    vmax = std::max(vmax, uv[1]);
  }
  int bu0 = p.width, bu1 = -1, bv0 = p.height, bv1 = -1;
  for (int v = 0; v < p.height; ++v)
    for (int u = 0; u < p.width; ++u)
      if (gpu.pixels[static_cast<std::size_t>(v) * p.width + u]) {
        bu0 = std::min(bu0, u);
        bu1 = std::max(bu1, u);
        bv0 = std::min(bv0, v);
        bv1 = std::max(bv1, v);
      }
  CHECK(std::abs(bu0 - umin) <= 1.0);
  CHECK(std::abs(bu1 - umax) <= 1.0);
  CHECK(std::abs(bv0 - vmin) <= 1.0);
  CHECK(std::abs(bv1 - vmax) <= 1.0);
}

TEST_CASE("render.Overlay outline mode draws the silhouette's edge where the CPU projects it") {
  const Projection p = carm_projection(kOblique);
  auto series = std::make_shared<MeshSeries>();
  const Mesh mesh = test::ellipsoid({-10, 5, 12}, {35, 30, 28});
  series->phases.push_back(std::make_shared<const Mesh>(mesh));
  OverlayRun o({{"mode", "outline"}, {"color", "#00ff00"}, {"line_width", 1}, {"caption", false}});
  o.n.ctx->set("series", std::shared_ptr<const MeshSeries>(series));
  o.n.ctx->set("projection", std::make_shared<const Projection>(p));
  const auto img = o.frame(black(p.width, p.height), phase_of(0, 1), 1'000'000'000, 1);
  const auto cpu = test::cpu_mask(mesh, p, p.width, p.height);
  int green = 0, off = 0;
  for (int v = 0; v < p.height; ++v)
    for (int u = 0; u < p.width; ++u) {
      const auto* px = &img->pixels[(static_cast<std::size_t>(v) * p.width + u) * 3];
      if (px[1] > 200 && px[0] < 60) {
        ++green;
        if (!test::near_boundary(cpu, p.width, p.height, u, v)) ++off;
      }
    }
  INFO("outline pixels " << green);
  CHECK(green > 200);
  CHECK(off == 0);
}

TEST_CASE("render.Overlay golden images for each mode, with ECG strip and caption") {
  const Projection p = carm_projection({{"primary_angle", -20.0},
                                        {"width", 256},
                                        {"height", 192},
                                        {"pixel_spacing_u", 1.2},
                                        {"pixel_spacing_v", 1.2}});
  const auto series = test::moving_series(4, 6.0, {-8, 0, 0});
  EcgSamples ecg;
  ecg.sample_rate_hz = 250;
  ecg.leads = {"II"};
  ecg.samples.resize(1);
  for (int i = 0; i < 1000; ++i) {
    const double t = i / 250.0, ph = std::fmod(t, 0.8);
    ecg.samples[0].push_back(static_cast<float>(1.1 * std::exp(-std::pow((ph - 0.1) / 0.012, 2)) +
                                                0.25 * std::exp(-std::pow((ph - 0.4) / 0.05, 2))));
  }
  ecg.t0_ns = 0;
  for (const std::string mode : {"surface", "wireframe", "outline", "surface_outline"}) {
    DYNAMIC_SECTION(mode) {
      OverlayRun o({{"mode", mode}, {"ecg_window_s", 3.0}});
      o.n.ctx->set("series", series);
      o.n.ctx->set("projection", std::make_shared<const Projection>(p));
      o.n.ctx->set_input("ecg", test::message_of(std::make_shared<const EcgSamples>(ecg), 0));
      for (double r : {0.9, 1.7, 2.5, 3.3}) {
        RPeak rp;
        rp.time_ns = static_cast<std::int64_t>(r * 1e9);
        o.n.ctx->set_input("rpeaks",
                           test::message_of(std::make_shared<const RPeak>(rp), rp.time_ns));
        o.frame(test::ramp_frame(256, 192), phase_of(2, 4), rp.time_ns + 1000, 1);  // collects it
      }
      o.n.ctx->emitted.clear();
      const auto img = o.frame(test::ramp_frame(256, 192), phase_of(2, 4), 3'900'000'000, 7);
      REQUIRE(img->width == 256);
      REQUIRE(img->height == 192);
      REQUIRE(img->channels == 3);
      test::check_golden(*img, "overlay_" + mode);
      CHECK(warning_pixels(*img) == 0);
    }
  }
}

TEST_CASE("render.Overlay draws the mesh of the phase it is given") {
  const Projection p = carm_projection(
      {{"width", 200}, {"height", 160}, {"pixel_spacing_u", 1.5}, {"pixel_spacing_v", 1.5}});
  const auto series = test::moving_series(5, 15.0, {-30, 0, 0}, {10, 10, 10});
  OverlayRun o({{"mode", "surface"}, {"opacity", 1.0}, {"color", "#ff0000"}, {"caption", false}});
  o.n.ctx->set("series", series);
  o.n.ctx->set("projection", std::make_shared<const Projection>(p));
  for (int k : {3, 0, 4, 1, 2}) {
    const auto img = o.frame(black(200, 160), phase_of(k, 5), 1'000'000'000 + k, 10 + k);
    double su = 0, sv = 0, n = 0;
    for (int v = 0; v < 160; ++v)
      for (int u = 0; u < 200; ++u)
        if (img->pixels[(static_cast<std::size_t>(v) * 200 + u) * 3] > 40) {
          su += u;
          sv += v;
          ++n;
        }
    REQUIRE(n > 50);
    const auto want = p.project({-30 + 15.0 * k, 0, 0});
    INFO("phase " << k);
    CHECK(su / n == Approx(want[0]).margin(1.0));
    CHECK(sv / n == Approx(want[1]).margin(1.0));
  }
}

TEST_CASE("render: window/level of 8- and 16-bit frames, and invert") {
  Gl gl;
  OverlayRenderer r;
  auto grey = [&](int bits, std::uint16_t value, double window, double level, bool invert) {
    auto f = std::make_shared<XrayFrame>();
    f->width = 8;
    f->height = 4;
    f->bits = bits;
    f->pixels.assign(32, value);
    OverlayStyle s;
    s.window = window;
    s.level = level;
    s.invert = invert;
    return static_cast<int>(r.render(*f, nullptr, -1, s, nullptr, {}).pixels[0]);
  };
  CHECK(std::abs(grey(8, 128, 0, 0, false) - 128) <= 1);  // full 8-bit range
  CHECK(std::abs(grey(8, 255, 0, 0, false) - 255) <= 1);
  CHECK(std::abs(grey(16, 32768, 0, 0, false) - 128) <= 1);       // full 16-bit range
  CHECK(std::abs(grey(16, 1200, 1000, 1000, false) - 179) <= 1);  // (1200-500)/1000
  CHECK(grey(16, 400, 1000, 1000, false) == 0);
  CHECK(grey(16, 4000, 1000, 1000, false) == 255);
  CHECK(grey(16, 4000, 1000, 1000, true) == 0);
  CHECK(std::abs(grey(8, 100, 100, 100, false) - 128) <= 1);
}

TEST_CASE("render: meshes are uploaded once per series, whatever the phase switching") {
  Gl gl;
  OverlayRenderer r;
  const auto s1 = test::moving_series(20, 1.0);
  const Projection p = carm_projection({{"width", 64}, {"height", 64}});
  const auto f = black(64, 64);
  for (int i = 0; i < 40; ++i) {
    r.set_series(s1);
    r.render(*f, &p, i % 20, {}, nullptr, {});
  }
  CHECK(r.meshes().uploads() == 1);
  CHECK(r.meshes().size() == 20);
  const auto s2 = test::moving_series(10, 1.0);
  r.set_series(s2);
  r.render(*f, &p, 9, {}, nullptr, {});
  CHECK(r.meshes().uploads() == 2);
  CHECK(r.meshes().size() == 10);
}

TEST_CASE("render.Overlay shows warnings when ECG, frames or tracking are stale") {
  const Projection p = carm_projection({{"width", 320}, {"height", 240}});
  const auto series = test::moving_series(4, 2.0);
  auto make = [&](json extra = json::object()) {
    json params = {{"mode", "outline"}, {"ecg_max_age_s", 1.0}, {"frame_gap_s", 1.0}};
    params.update(extra);
    OverlayRun o(params);
    o.n.ctx->set("series", series);
    o.n.ctx->set("projection", std::make_shared<const Projection>(p));
    return o;
  };
  const std::int64_t s = 1'000'000'000;
  SECTION("fresh inputs: no warning") {
    auto o = make();
    auto img = o.frame(black(320, 240), phase_of(1, 4), 5 * s, 1);
    CHECK(warning_pixels(*img) == 0);
    img = o.frame(black(320, 240), phase_of(2, 4), 5 * s + s / 15, 2);
    CHECK(warning_pixels(*img) == 0);
  }
  SECTION("phase fallback (no R-peaks)") {
    auto o = make();
    CHECK(warning_pixels(*o.frame(black(320, 240), phase_of(0, 4, true), 5 * s, 1)) > 100);
  }
  SECTION("ECG older than ecg_max_age_s") {
    auto o = make();
    EcgSamples e;
    e.sample_rate_hz = 100;
    e.samples = {std::vector<float>(10, 0.0f)};
    e.t0_ns = 1 * s;
    o.n.ctx->set_input("ecg", test::message_of(std::make_shared<const EcgSamples>(e), e.t0_ns));
    CHECK(warning_pixels(*o.frame(black(320, 240), phase_of(1, 4), 1 * s + s / 2, 1)) == 0);
    CHECK(warning_pixels(*o.frame(black(320, 240), phase_of(1, 4), 3 * s, 2)) > 100);
  }
  SECTION("frames interrupted") {
    auto o = make();
    CHECK(warning_pixels(*o.frame(black(320, 240), phase_of(1, 4), 5 * s, 1)) == 0);
    CHECK(warning_pixels(*o.frame(black(320, 240), phase_of(1, 4), 8 * s, 2)) > 100);
  }
  SECTION("tracking lost or stale") {
    auto o = make({{"tracking_max_age_s", 0.5}});
    Pose pose;
    o.n.ctx->set_input("pose", test::message_of(std::make_shared<const Pose>(pose), 5 * s));
    CHECK(warning_pixels(*o.frame(black(320, 240), phase_of(1, 4), 5 * s + s / 10, 1)) == 0);
    CHECK(warning_pixels(*o.frame(black(320, 240), phase_of(1, 4), 6 * s, 2)) > 100);
    pose.valid = false;
    o.n.ctx->set_input("pose", test::message_of(std::make_shared<const Pose>(pose), 6 * s));
    CHECK(warning_pixels(*o.frame(black(320, 240), phase_of(1, 4), 6 * s + s / 10, 3)) > 100);
  }
  SECTION("no mesh series yet: the frame is still shown, with a warning") {
    OverlayRun o({});
    auto img = o.frame(test::ramp_frame(320, 240), phase_of(1, 4), 5 * s, 1);
    CHECK(warning_pixels(*img) > 100);
    CHECK(img->pixels[(100 * 320 + 300) * 3] > 100);  // the bright right side of the ramp
  }
}

TEST_CASE("render.Overlay refuses a mesh and projection in different frames, naming both") {
  const Projection p = carm_projection({{"width", 64}, {"height", 64}});
  auto series = std::make_shared<MeshSeries>();
  auto m = std::make_shared<Mesh>(test::ellipsoid({0, 0, 0}, {10, 10, 10}));
  m->frame = "patient";
  series->phases.push_back(m);
  OverlayRun o({});
  o.n.ctx->set("series", std::shared_ptr<const MeshSeries>(series));
  o.n.ctx->set("projection", std::make_shared<const Projection>(p));
  o.n.ctx->set_input("frame", test::message_of(black(64, 64), 0, 1));
  o.n.ctx->set_input("phase",
                     test::message_of(std::make_shared<const CardiacPhase>(phase_of(0, 1)), 0, 1));
  REQUIRE_THROWS_WITH(o.n.fire(),
                      Catch::Contains("frame 'patient'") && Catch::Contains("frame 'carm'"));
}

TEST_CASE("render.Overlay param errors are clear") {
  const NodeDecl* d = NodeRegistry::instance().find("render.Overlay");
  REQUIRE(d);
  auto node = d->factory();
  Params p(*d, json{{"color", "reddish"}}, ".");
  REQUIRE_THROWS_WITH(node->configure(p),
                      Catch::Contains("param 'color'") && Catch::Contains("\"reddish\""));
}

TEST_CASE("render.Overlay renders from whichever thread calls it (as TBB does)") {
  const Projection p = carm_projection({{"width", 512}, {"height", 512}});
  const auto series = test::moving_series(20, 1.0);
  OverlayRun o(json{{"mode", "surface_outline"}});
  o.n.ctx->set("series", series);
  o.n.ctx->set("projection", std::make_shared<const Projection>(p));
  EcgSamples e;
  e.sample_rate_hz = 500;
  e.leads = {"II"};
  for (int k = 0; k < 40; ++k) {
    std::thread t([&, k] {
      e.first_sample = static_cast<std::uint64_t>(k) * 20;
      e.t0_ns = k * 40'000'000LL;
      e.samples = {std::vector<float>(20, static_cast<float>(k % 5) * 0.1f)};
      o.n.ctx->set_input("ecg", test::message_of(std::make_shared<const EcgSamples>(e), e.t0_ns));
      auto f = test::ramp_frame(512, 512, 8);
      o.frame(f, phase_of(k % 20, 20), e.t0_ns + 30'000'000, static_cast<std::uint64_t>(k));
    });
    t.join();
  }
  CHECK(o.n.ctx->out<Image2D>("image").size() == 40);
}
