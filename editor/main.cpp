// cathflow/editor/main.cpp — `cathflow-editor [GRAPH] [--script FILE] [--procedure GRAPH] ...`
#include <CLI/CLI.hpp>
#include <iostream>

#include "core/sys/heap.hpp"
#include "editor/app.hpp"

int main(int argc, char** argv) {
  cathflow::sys::keep_freed_memory_for_reuse();
  CLI::App cli{"cathflow-editor: build, run, inspect and save cathflow pipelines"};
  cathflow::editor::AppOptions o;
  std::string graph, script, procedure, state_dir, size = "1600x1000";
  cli.add_option("graph", graph, "graph file to open");
  cli.add_option("--script", script,
                 "run the editor from a command file (see editor/script.hpp), then exit");
  cli.add_option("--procedure", procedure,
                 "procedure mode: the graph locked, large start/stop, overlay full screen");
  cli.add_option("--state-dir", state_dir, "folder for the recovery file and recent files")
      ->default_str(cathflow::editor::default_state_dir().string());
  cli.add_option("--autosave", o.autosave_s, "seconds between autosaves of unsaved work")
      ->default_val(30)
      ->check(CLI::Range(1.0, 86400.0));
  cli.add_option("--size", size, "window size WxH")->default_val("1600x1000");
  bool no_vsync = false;
  cli.add_flag("--no-vsync", no_vsync, "draw as fast as possible");
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return cli.exit(e) == 0 ? 0 : 2;
  }
  int w = 0, h = 0;
  if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w < 320 || h < 240 || w > 16384 ||
      h > 16384) {
    std::cerr << "cathflow-editor: --size: expected WxH (at least 320x240), found '" << size
              << "'\n";
    return 2;
  }
  if (!procedure.empty() && !graph.empty()) {
    std::cerr << "cathflow-editor: give either GRAPH or --procedure GRAPH, not both\n";
    return 2;
  }
  o.graph = graph;
  o.script = script;
  o.procedure = procedure;
  o.state_dir = state_dir;
  o.width = w;
  o.height = h;
  o.vsync = !no_vsync && script.empty();
  cathflow::editor::App app(o);
  return app.run();
}
