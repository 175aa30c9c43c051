// bench/editor_canvas — how smooth the editor stays with a big graph.
//
// Generates a 500-node / 700-link graph (20 counters, 260 scales, 220 adders in 25 layered
// columns, every input linked from an earlier column, fixed seed), opens it in the real editor
// (App: menus, panels, canvas, status bar — everything a user sees) and times whole frames,
// vsync off, for: idle with the whole graph framed (every node and link on screen, the worst
// case for drawing), idle at 100 % zoom, panning (a few pixels per frame) and zooming (in and
// out about the centre). Goal from issue 11: >= 60 frames/s. There is no ImGui node-editor
// peer in Debian to run beside it; the issue quotes users' reports of < 1 frame/s (imnodes) and
// about 150 (imgui-node-editor) at 500 nodes, which are not measured here. Each frame is split
// into the UI build (our canvas and panels plus ImGui, on the CPU) and GL (drawing and swap:
// under Xvfb that is Mesa llvmpipe, software rasterisation competing for the same CPU); the
// last row, the same editor with an empty graph, is the renderer's floor on this machine.
// "CPU" is this process's CPU time per frame over all its threads (the UI thread and
// llvmpipe's rasteriser threads): other engineers' compiles stretch wall time much more than
// it, so compare CPU figures between runs on a busy machine and frame rates on a quiet one.
// The load average is printed at the start and end; the last line is each case above the floor
// measured in the same run. --screenshots DIR saves one PNG per case to check the look.
//
//   xvfb-run -a -s "-screen 0 1920x1080x24" build/bin/bench_editor_canvas [--frames N]
//       [--screenshots DIR]
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include "core/graph/graph_io.hpp"
#include "core/sys/heap.hpp"
#include "editor/app.hpp"

using namespace cathflow;
using namespace cathflow::editor;

namespace {

Graph generate(unsigned seed) {
  Graph g;
  std::mt19937 rng(seed);
  constexpr int kCols = 25, kRows = 20;
  std::vector<std::vector<std::string>> cols(kCols);
  int adds = 220, scales = 260;
  for (int c = 0; c < kCols; ++c)
    for (int r = 0; r < kRows; ++r) {
      std::string type = "core.Counter";
      if (c > 0) {
        // Spread the adders evenly over the columns.
        const bool add = adds > 0 && (scales == 0 || std::uniform_int_distribution<int>(
                                                         0, adds + scales - 1)(rng) < adds);
        type = add ? "core.Add" : "core.Scale";
        (add ? adds : scales)--;
      }
      std::string id = "n";  // built with += (GCC 12 warns falsely on a + chain here)
      id += std::to_string(c);
      id += '_';
      id += std::to_string(r);
      NodeInstance& n = g.add_node(id, type);
      n.ui = json{{"pos", json::array({c * 260, r * 150})}};
      cols[static_cast<std::size_t>(c)].push_back(id);
    }
  for (int c = 1; c < kCols; ++c)
    for (const auto& id : cols[static_cast<std::size_t>(c)]) {
      const bool is_add = g.find_node(id)->type == "core.Add";
      for (const char* in :
           is_add ? std::vector<const char*>{"a", "b"} : std::vector<const char*>{"in"}) {
        // Mostly from the previous column, sometimes from further back (long links).
        int back = 1;
        if (c >= 2 && std::uniform_int_distribution<int>(0, 9)(rng) >= 8)
          back = std::uniform_int_distribution<int>(2, std::min(c, 6))(rng);
        const auto& src = cols[static_cast<std::size_t>(std::max(0, c - back))];
        const std::string from =
            src[std::uniform_int_distribution<std::size_t>(0, src.size() - 1)(rng)];
        const char* out = g.find_node(from)->type == "core.Add" ? "sum" : "out";
        g.add_link(PortRef{from, out}, PortRef{id, in});
      }
    }
  return g;
}

struct Stats {
  double mean = 0, p50 = 0, p95 = 0, max = 0;
};
Stats stats(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  Stats s;
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  s.p50 = v[v.size() / 2];
  s.p95 = v[std::min(v.size() - 1, v.size() * 95 / 100)];
  s.max = v.back();
  return s;
}

// CPU time of this process (all threads: the UI thread and llvmpipe's rasteriser threads) in
// ms. Under load from other processes wall time stretches, this much less.
double process_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) * 1e-6;
}

}  // namespace

int main(int argc, char** argv) {
  // The heap settings of cathflow-editor's main(), so the figures are the editor's.
  sys::keep_freed_memory_for_reuse();
  int frames = 300;
  std::filesystem::path shots;  // --screenshots DIR: one PNG per case, to check the look
  for (int i = 1; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--frames")) frames = std::max(10, std::atoi(argv[i + 1]));
    if (!std::strcmp(argv[i], "--screenshots")) shots = argv[i + 1];
  }
  const Graph g = generate(11);
  const auto file = std::filesystem::temp_directory_path() / "cathflow_bench_editor_canvas.json";
  save_graph(g, file);
  AppOptions o;
  o.width = 1600;
  o.height = 1000;
  o.vsync = false;
  o.state_dir = std::filesystem::temp_directory_path() / "cathflow_bench_editor_state";
  App app(o);
  if (!app.init_window()) {
    std::fprintf(stderr, "bench_editor_canvas: no display (run under xvfb-run)\n");
    return 2;
  }
  if (!app.action_open(file)) {
    std::fprintf(stderr, "bench_editor_canvas: cannot open the generated graph\n");
    return 2;
  }
  std::printf("graph: %zu nodes, %zu links; window %dx%d, vsync off, %d frames per case\n",
              app.doc().graph().nodes().size(), app.doc().graph().links().size(), o.width, o.height,
              frames);
  std::printf(
      "renderer: %s (Mesa llvmpipe under Xvfb is software rasterisation on the CPU);\n"
      "machine: 2 cores shared with other engineers compiling, so figures are pessimistic\n",
      "OpenGL 3 via GLFW");
  auto load_average = [] {
    std::ifstream in("/proc/loadavg");
    std::string a, b, c;
    in >> a >> b >> c;
    return a + " " + b + " " + c;
  };
  std::printf("load average at start: %s\n", load_average().c_str());
  for (int i = 0; i < 20; ++i) app.frame();  // fonts, layout, first uploads

  struct Row {
    std::string name;
    double mean_ms, cpu_ms;
  };
  std::vector<Row> rows;
  auto run_case = [&](const char* name, auto&& before_frame) {
    std::vector<double> ms, ui, render;
    const double cpu0 = process_cpu_ms();
    int nodes = 0, links = 0, vertices = 0;
    for (int i = 0; i < frames; ++i) {
      before_frame(i);
      const auto t0 = std::chrono::steady_clock::now();
      app.frame();
      ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      ui.push_back(app.last_ui_ms());
      render.push_back(app.last_render_ms());
      vertices = std::max(vertices, app.last_vertex_count());
      nodes = std::max(nodes, app.canvas().drawn_nodes());
      links = std::max(links, app.canvas().drawn_links());
    }
    const double cpu = (process_cpu_ms() - cpu0) / frames;
    if (!shots.empty()) {
      std::string f = name;
      for (char& c : f)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      app.request_screenshot(shots / (f + ".png"));
      app.frame();
    }
    const Stats s = stats(ms), u = stats(ui), r = stats(render);
    rows.push_back({name, s.mean, cpu});
    std::printf(
        "%-26s frame mean %6.2f ms p95 %6.2f -> %6.1f frames/s (%.2fx the 60/s goal) | UI build "
        "mean %5.2f ms p95 %5.2f -> %6.0f/s (%.1fx) | GL %6.2f ms | CPU %6.2f ms | %d nodes, %d "
        "links, %d "
        "vertices\n",
        name, s.mean, s.p95, 1000.0 / s.mean, 1000.0 / s.mean / 60.0, u.mean, u.p95,
        1000.0 / u.mean, 1000.0 / u.mean / 60.0, r.mean, cpu, nodes, links, vertices);
  };
  app.canvas().frame_all(app.doc());
  app.frame();
  const Point framed_pan = app.canvas().pan();
  const float framed_zoom = app.canvas().zoom();
  run_case("idle, all 500 on screen", [](int) {});
  const ImVec2 centre = app.canvas().canvas_to_screen(app.canvas().view_center());
  run_case("pan, all on screen", [&](int i) {
    const Point p = app.canvas().pan();
    const float d = (i / 60) % 2 ? -4.0f : 4.0f;
    app.canvas().set_view({p.x + d / app.canvas().zoom(), p.y + d * 0.5f / app.canvas().zoom()},
                          app.canvas().zoom());
  });
  app.canvas().set_view(framed_pan, framed_zoom);
  run_case("zoom in/out about centre",
           [&](int i) { app.canvas().zoom_at((i / 60) % 2 ? 1 / 1.02f : 1.02f, centre); });
  app.canvas().set_view({-1500, -1200}, 1.0f);
  run_case("idle at 100 % zoom", [](int) {});
  run_case("pan at 100 % zoom", [&](int i) {
    const Point p = app.canvas().pan();
    const float d = (i / 60) % 2 ? -6.0f : 6.0f;
    app.canvas().set_view({p.x + d, p.y}, 1.0f);
  });
  // The same window with an empty graph: what this renderer costs before any node is drawn.
  app.action_new();
  run_case("empty graph (floor)", [](int) {});
  std::printf("load average at end: %s\nabove the floor (same run):", load_average().c_str());
  for (std::size_t i = 0; i + 1 < rows.size(); ++i)
    std::printf("%s %s %+.2f ms (CPU %+.2f ms)", i ? ";" : "", rows[i].name.c_str(),
                rows[i].mean_ms - rows.back().mean_ms, rows[i].cpu_ms - rows.back().cpu_ms);
  std::printf("\n");
  app.shutdown_window();
  std::filesystem::remove(file);
  return 0;
}
