// bench/overlay — the overlay renderer at procedure size: 1024 x 1024 16-bit X-ray frames, a
// series of 20 phase meshes of ~15,000 triangles each, the phase switching on every frame, the
// ECG strip and caption drawn, the composed frame read back into an Image2D (what render.Overlay
// does per frame). The floor, in the same run on the same context: a plain textured-quad draw of
// the same frames (upload, one quad, read-back). Prints frames/s, p50/p99/max frame time and
// the ratio to the floor; goal >= 30 frames/s sustained and p99 <= 33 ms on llvmpipe. Every mode
// is measured in one run (or the one --mode names), with the machine's load average printed
// beside the figures (the machine is shared), then a per-pass breakdown (frame, mesh,
// annotations, read-back; glFinish() after each pass) of each mode.
//   bench_overlay [--frames N] [--mode surface|wireframe|outline|surface_outline] [--no-ecg]
//                 [--no-mesh] [--no-passes] [--steady-malloc] [--save FOLDER]
// --save writes one composed frame per mode (PPM) into FOLDER; --steady-malloc keeps freed memory
// for reuse as the cathflow CLI and the editor do (core/sys/heap.hpp); without it, glibc's
// defaults (the renderer alone, as a library user might embed it).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "core/sys/heap.hpp"
#include "nodes/registration/carm.hpp"
#include "nodes/render/gl.hpp"
#include "nodes/render/overlay.hpp"

using namespace cathflow;
using namespace cathflow::render;
using Clock = std::chrono::steady_clock;

namespace {

std::shared_ptr<const Mesh> ellipsoid(Vec3 c, Vec3 r, int nu, int nv) {
  auto m = std::make_shared<Mesh>();
  m->frame = "carm";
  const double pi = 3.14159265358979323846;
  m->vertices.push_back({c.x, c.y, c.z + r.z});
  for (int j = 1; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const double th = pi * j / nv, ph = 2 * pi * i / nu;
      // a little bumpy, so the mesh is not a perfect quadric
      const double k = 1 + 0.05 * std::sin(5 * th) * std::cos(3 * ph);
      m->vertices.push_back({c.x + k * r.x * std::sin(th) * std::cos(ph),
                             c.y + k * r.y * std::sin(th) * std::sin(ph),
                             c.z + k * r.z * std::cos(th)});
    }
  m->vertices.push_back({c.x, c.y, c.z - r.z});
  auto id = [&](int j, int i) { return static_cast<std::uint32_t>(1 + (j - 1) * nu + (i % nu)); };
  const auto s = static_cast<std::uint32_t>(m->vertices.size() - 1);
  for (int i = 0; i < nu; ++i) m->triangles.push_back({0, id(1, i), id(1, i + 1)});
  for (int j = 1; j < nv - 1; ++j)
    for (int i = 0; i < nu; ++i) {
      m->triangles.push_back({id(j, i), id(j + 1, i), id(j + 1, i + 1)});
      m->triangles.push_back({id(j, i), id(j + 1, i + 1), id(j, i + 1)});
    }
  for (int i = 0; i < nu; ++i) m->triangles.push_back({id(nv - 1, i), s, id(nv - 1, i + 1)});
  return m;
}

double cpu_ms() {  // the process's CPU time, all threads (llvmpipe's rasteriser threads too)
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

struct Stats {
  double fps, p50, p99, max, cpu = 0;
};
Stats stats(std::vector<double> ms, double total_s) {
  std::sort(ms.begin(), ms.end());
  auto q = [&](double f) {
    return ms[std::min(ms.size() - 1, static_cast<std::size_t>(f * ms.size()))];
  };
  return {ms.size() / total_s, q(0.5), q(0.99), ms.back()};
}

std::string load_average() {
  std::ifstream f("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  if (!(f >> a >> b >> c)) return "load average unknown";
  char buf[96];
  std::snprintf(buf, sizeof buf, "load average %.2f %.2f %.2f (1/5/15 min)", a, b, c);
  return buf;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

const char* const kQuadFs = R"(#version 330 core
in vec2 uv;
uniform sampler2D img;
out vec4 frag;
void main() { float g = texture(img, vec2(uv.x, 1.0 - uv.y)).r * 16.0; frag = vec4(g, g, g, 1.0); })";

}  // namespace

int main(int argc, char** argv) {
  int frames = 300;
  std::vector<std::string> modes = {"surface", "wireframe", "outline", "surface_outline"};
  bool no_ecg = false, no_mesh = false, passes = true, steady_malloc = false;
  std::string save;  // folder for one composed frame per mode (PPM), to look at
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--frames") && i + 1 < argc)
      frames = std::max(20, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--no-ecg"))
      no_ecg = true;
    else if (!std::strcmp(argv[i], "--no-mesh"))
      no_mesh = true;
    else if (!std::strcmp(argv[i], "--no-passes"))
      passes = false;
    else if (!std::strcmp(argv[i], "--steady-malloc"))
      steady_malloc = true;
    else if (!std::strcmp(argv[i], "--save") && i + 1 < argc)
      save = argv[++i];
    else if (!std::strcmp(argv[i], "--mode") && i + 1 < argc) {
      modes = {argv[++i]};
      try {
        (void)overlay_mode_from_string(modes[0]);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_overlay: %s\n", e.what());
        return 2;
      }
    } else {
      std::fprintf(
          stderr,
          "usage: bench_overlay [--frames N] [--mode surface|wireframe|outline|surface_outline] "
          "[--no-ecg] [--no-mesh] [--no-passes] [--steady-malloc] [--save FOLDER]\n");
      return 2;
    }
  }
  if (steady_malloc) {
    // As the cathflow CLI and the editor run (core/sys/heap.hpp).
    sys::keep_freed_memory_for_reuse();
  }
  const int W = 1024, H = 1024, P = 20;
  registration::CArmGeometry g;
  g.primary_angle_deg = 30;
  g.secondary_angle_deg = 10;
  g.width = W;
  g.height = H;
  g.pixel_spacing_mm = {0.3, 0.3};
  const Projection proj = registration::carm_projection(g);

  auto series = std::make_shared<MeshSeries>();
  std::size_t tris = 0;
  for (int k = 0; k < P; ++k) {
    const double s = 1.0 - 0.25 * std::sin(3.14159265 * k / P);
    auto m = ellipsoid({5, -3, 8}, {38 * s, 30 * s, 45}, 125, 61);
    tris += m->triangles.size();
    series->phases.push_back(m);
  }
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 600);
  std::vector<XrayFrame> fr(8);
  for (int f = 0; f < 8; ++f) {
    fr[f].width = W;
    fr[f].height = H;
    fr[f].bits = 16;
    fr[f].pixels.resize(static_cast<std::size_t>(W) * H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        fr[f].pixels[static_cast<std::size_t>(y) * W + x] = static_cast<std::uint16_t>(
            std::clamp(20000 + 15000 * std::sin(0.01 * x + f) * std::cos(0.013 * y) + noise(rng),
                       0.0, 65535.0));
  }
  EcgStrip ecg;
  ecg.sample_rate_hz = 500;
  for (int i = 0; i < 3000; ++i) {
    const double t = i / 500.0, ph = std::fmod(t, 0.85);
    ecg.mv.push_back(static_cast<float>(1.2 * std::exp(-std::pow((ph - 0.1) / 0.012, 2)) +
                                        0.3 * std::exp(-std::pow((ph - 0.4) / 0.05, 2))));
  }
  for (double r = 0.1; r < 6; r += 0.85) ecg.rpeak_times_s.push_back(r);
  ecg.window_s = 4;

  OffscreenContext ctx;
  OffscreenContext::Current cur(ctx);
  std::printf(
      "bench/overlay: %dx%d 16-bit frames, %d phase meshes, %.0f triangles each, %d frames "
      "per figure%s%s\n",
      W, H, P, static_cast<double>(tris) / P, frames, no_mesh ? ", no mesh" : "",
      no_ecg ? ", no ECG strip" : "");
  std::printf("renderer: %s\n", OffscreenContext::renderer_string().c_str());
  std::printf("malloc: %s\n", steady_malloc ? "steady (trim threshold 256 MB, mmap threshold 32 MB)"
                                            : "glibc defaults");
  const char* lp = std::getenv("LP_NUM_THREADS");
  std::printf("LP_NUM_THREADS=%s; shared 2-core machine (other builds may be running)\n",
              lp ? lp : "(unset: one per core)");
  OverlayRenderer r;
  const auto t_up0 = Clock::now();
  const double c_up0 = cpu_ms();
  r.set_series(series);
  glFinish();
  const double upload_ms = std::chrono::duration<double, std::milli>(Clock::now() - t_up0).count();
  std::printf("series upload (once): %.1f ms (CPU %.1f ms) for %d meshes\n", upload_ms,
              cpu_ms() - c_up0, P);

  // Floor: the same frames uploaded and drawn as one textured quad, read back.
  Program quad(kFullscreenVertexShader, kQuadFs, "bench quad");
  FullscreenPass fs;
  Framebuffer fb;
  fb.ensure(W, H, false);
  GLuint tex = 0;
  glGenTextures(1, &tex);
  glBindTexture(GL_TEXTURE_2D, tex);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R16, W, H, 0, GL_RED, GL_UNSIGNED_SHORT, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  auto run_floor = [&](int n, std::vector<double>* ms) {
    for (int i = 0; i < n; ++i) {
      const auto t0 = Clock::now();
      fb.bind();
      glBindTexture(GL_TEXTURE_2D, tex);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 2);
      glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, W, H, GL_RED, GL_UNSIGNED_SHORT,
                      fr[i % 8].pixels.data());
      quad.use();
      glUniform1i(quad.uniform("img"), 0);
      fs.draw();
      Image2D img = read_rgb(W, H);
      if (ms) ms->push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      if (img.pixels.empty()) return;
    }
  };
  OverlayStyle style;
  auto run_overlay = [&](int n, std::vector<double>* ms, std::vector<OverlayPassTimes>* pt) {
    for (int i = 0; i < n; ++i) {
      const auto t0 = Clock::now();
      OverlayText text;
      text.phase_caption = "PHASE " + std::to_string(i % P) + "/20";
      ecg.now_s = 4.0 + 0.0667 * (i % 20);
      Image2D img =
          r.render(fr[i % 8], &proj, no_mesh ? -1 : i % P, style, no_ecg ? nullptr : &ecg, text);
      if (ms) ms->push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      if (pt) pt->push_back(r.pass_times());
      if (img.pixels.empty()) return;
    }
  };
  auto row = [](const std::string& name, const Stats& s) {
    std::printf("%-26s %8.1f %8.2f %8.2f %8.2f %9.2f\n", name.c_str(), s.fps, s.p50, s.p99, s.max,
                s.cpu);
  };

  std::printf("before: %s\n", load_average().c_str());
  run_floor(20, nullptr);
  std::vector<double> floor_ms;
  auto t0 = Clock::now();
  double c0 = cpu_ms();
  run_floor(frames, &floor_ms);
  Stats f = stats(floor_ms, std::chrono::duration<double>(Clock::now() - t0).count());
  f.cpu = (cpu_ms() - c0) / frames;
  std::printf("%-26s %8s %8s %8s %8s %9s\n", "", "frames/s", "p50 ms", "p99 ms", "max ms",
              "CPU ms/f");
  row("textured quad (floor)", f);
  bool all_met = true;
  std::vector<std::pair<std::string, Stats>> results;
  for (const auto& mode : modes) {
    style.mode = overlay_mode_from_string(mode);
    run_overlay(20, nullptr, nullptr);
    std::vector<double> over_ms;
    t0 = Clock::now();
    c0 = cpu_ms();
    run_overlay(frames, &over_ms, nullptr);
    Stats o = stats(over_ms, std::chrono::duration<double>(Clock::now() - t0).count());
    o.cpu = (cpu_ms() - c0) / frames;
    row("overlay " + mode, o);
    if (!save.empty()) {
      OverlayText text;
      text.phase_caption = "PHASE 5/20";
      ecg.now_s = 4.0;
      const Image2D img =
          r.render(fr[0], &proj, no_mesh ? -1 : 5, style, no_ecg ? nullptr : &ecg, text);
      const std::string path = save + "/overlay_" + mode + ".ppm";
      if (FILE* out = std::fopen(path.c_str(), "wb")) {
        std::fprintf(out, "P6\n%d %d\n255\n", img.width, img.height);
        std::fwrite(img.pixels.data(), 1, img.pixels.size(), out);
        std::fclose(out);
      } else {
        std::fprintf(stderr, "bench_overlay: cannot write %s\n", path.c_str());
        return 1;
      }
    }
    results.emplace_back(mode, o);
    all_met = all_met && o.fps >= 30 && o.p99 <= 33;
  }
  std::printf("after: %s\n", load_average().c_str());
  for (const auto& [mode, o] : results)
    std::printf(
        "overlay %s / floor: %.2f x the frame time (p50), %.0f %% of the floor's frames/s; "
        "goal >= 30 frames/s and p99 <= 33 ms: %s\n",
        mode.c_str(), o.p50 / f.p50, 100.0 * o.fps / f.fps,
        (o.fps >= 30 && o.p99 <= 33) ? "met" : "NOT met");

  if (passes) {
    // Where a frame's time goes: glFinish() after each pass (serialises the driver's threads,
    // so the sum is a little above the frame time measured above).
    const int n = std::max(20, frames / 5);
    std::printf(
        "per pass, median over %d frames (glFinish after each pass), wall ms | CPU ms of "
        "all threads:\n",
        n);
    std::printf("%-24s %6s %6s %6s %6s %6s | %6s %6s %6s %6s %6s\n", "", "frame", "mesh", "annot",
                "read", "sum", "frame", "mesh", "annot", "read", "sum");
    r.set_profiling(true);
    for (const auto& mode : modes) {
      style.mode = overlay_mode_from_string(mode);
      std::vector<OverlayPassTimes> pt, pc;
      for (int i = 0; i < n; ++i) {
        std::vector<OverlayPassTimes> one;
        run_overlay(1, nullptr, &one);
        pt.push_back(one.back());
        pc.push_back(r.pass_cpu_times());
      }
      auto col = [](const std::vector<OverlayPassTimes>& v, double OverlayPassTimes::*m) {
        std::vector<double> x;
        for (const auto& t : v) x.push_back(t.*m);
        return median(x);
      };
      auto sum = [](const std::vector<OverlayPassTimes>& v) {
        std::vector<double> x;
        for (const auto& t : v)
          x.push_back(t.frame_ms + t.mesh_ms + t.annotations_ms + t.readback_ms);
        return median(x);
      };
      using T = OverlayPassTimes;
      std::printf("%-24s %6.2f %6.2f %6.2f %6.2f %6.2f | %6.2f %6.2f %6.2f %6.2f %6.2f\n",
                  mode.c_str(), col(pt, &T::frame_ms), col(pt, &T::mesh_ms),
                  col(pt, &T::annotations_ms), col(pt, &T::readback_ms), sum(pt),
                  col(pc, &T::frame_ms), col(pc, &T::mesh_ms), col(pc, &T::annotations_ms),
                  col(pc, &T::readback_ms), sum(pc));
    }
    r.set_profiling(false);
    std::printf("at the end: %s\n", load_average().c_str());
  }
  std::printf("goal met in every mode measured: %s\n", all_met ? "yes" : "NO");
  glDeleteTextures(1, &tex);
  return 0;
}
