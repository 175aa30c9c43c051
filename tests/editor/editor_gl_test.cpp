// tests/editor/editor_gl_test.cpp — the real editor under Xvfb, driven by `--script`.
//
// For every graph in graphs/: open, add a node, link it, change params, undo/redo, save and
// screenshot; the saved file must equal what was built (checked against the same edits made
// with core's API) and the screenshot must not be blank. A link core refuses is refused in the
// editor with core's reason; a crash leaves a recovery file that the next start offers back;
// procedure mode refuses edits.
#include <stb_image.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <fstream>
#include <set>

#include "core/graph/graph_io.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
namespace fs = std::filesystem;

namespace {

bool have_display() {
  const char* d = std::getenv("DISPLAY");
  return d && *d;
}

#define REQUIRE_DISPLAY()                                              \
  if (!have_display()) {                                               \
    WARN("skipped: no X display (CTest runs this under xvfb-run -a)"); \
    return;                                                            \
  }

test::CommandResult run_script(const fs::path& dir, const std::string& script,
                               const std::string& extra = "") {
  const fs::path file = dir / "script.txt";
  std::ofstream(file) << script;
  const fs::path exe = test::binary_dir() / "bin" / "cathflow-editor";
  return test::run_command(test::shell_quote(exe.string()) + " --state-dir " +
                           test::shell_quote((dir / "state").string()) + " --size 1280x800 " +
                           extra + " --script " + test::shell_quote(file.string()));
}

/// Not blank: many distinct colours and some contrast.
void check_screenshot(const fs::path& png) {
  int w = 0, h = 0, n = 0;
  unsigned char* px = stbi_load(png.c_str(), &w, &h, &n, 3);
  REQUIRE(px);
  CHECK(w == 1280);
  CHECK(h == 800);
  std::set<unsigned> colours;
  double sum = 0, sum2 = 0;
  const std::size_t count = static_cast<std::size_t>(w) * h;
  for (std::size_t i = 0; i < count; i += 7) {
    const unsigned c = px[i * 3] << 16 | px[i * 3 + 1] << 8 | px[i * 3 + 2];
    colours.insert(c);
    const double l = (px[i * 3] + px[i * 3 + 1] + px[i * 3 + 2]) / 3.0;
    sum += l;
    sum2 += l * l;
  }
  stbi_image_free(px);
  const double samples = static_cast<double>((count + 6) / 7);
  const double sd = std::sqrt(std::max(0.0, sum2 / samples - (sum / samples) * (sum / samples)));
  INFO(png.string() << ": " << colours.size() << " colours, sd " << sd);
  CHECK(colours.size() > 50);
  CHECK(sd > 8);
}

json strip_ui(json j) {
  for (auto& n : j["nodes"]) n.erase("ui");
  return j;
}

/// Path params (given or default) that name existing files, made absolute against the graph's
/// folder: a graph saved elsewhere must still name the same files.
json resolve_paths(json j, const fs::path& base) {
  for (auto& n : j["nodes"]) {
    const NodeDecl* d = NodeRegistry::instance().find(n["type"].get<std::string>());
    if (!d) continue;
    for (const auto& p : d->params) {
      if (p.type != ParamType::Path) continue;
      const json v = n["params"].contains(p.name) ? n["params"][p.name] : p.default_value;
      if (!v.is_string() || v.get<std::string>().empty()) continue;
      const fs::path rel = v.get<std::string>();
      if (!rel.is_absolute() && fs::exists(base / rel))
        n["params"][p.name] = fs::weakly_canonical(base / rel).string();
    }
  }
  return j;
}

}  // namespace

TEST_CASE("scripted edits of every saved graph round-trip through the editor", "[editor][gl]") {
  REQUIRE_DISPLAY();
  std::vector<fs::path> graphs;
  for (const auto& e : fs::directory_iterator(test::source_dir() / "graphs"))
    if (e.path().extension() == ".json") graphs.push_back(e.path());
  std::sort(graphs.begin(), graphs.end());
  REQUIRE(graphs.size() >= 4);
  for (const auto& g : graphs) {
    DYNAMIC_SECTION(g.filename().string()) {
      const fs::path dir = test::temp_dir("editor_gl_graph_" + g.stem().string());
      LoadResult orig = load_graph(g);
      REQUIRE_FALSE(orig.graph.nodes().empty());
      // Link the probe from the first output of the first node that has one.
      std::string from;
      for (const auto& n : orig.graph.nodes()) {
        const NodeDecl* d = NodeRegistry::instance().find(n.type);
        if (d && !d->outputs.empty()) {
          from = n.id + "." + d->outputs[0].name;
          break;
        }
      }
      REQUIRE_FALSE(from.empty());
      const fs::path saved = dir / "saved.json", shot = dir / "shot.png";
      const std::string script = "open " + g.string() + "\n" +
                                 "add-node core.Sink 300 700 as ed_probe\n"
                                 "link " +
                                 from +
                                 " ed_probe.in\n"
                                 "set-param ed_probe format csv\n"
                                 "set-param ed_probe keep_payloads 3\n"
                                 "undo\n"
                                 "expect-links " +
                                 std::to_string(orig.graph.links().size() + 1) +
                                 "\n"
                                 "redo\n"
                                 "undo\nundo\nundo\nundo\nexpect-nodes " +
                                 std::to_string(orig.graph.nodes().size()) +
                                 "\nexpect-dirty no\nredo\nredo\nredo\nredo\n"
                                 "expect-dirty yes\n"
                                 "save " +
                                 saved.string() +
                                 "\n"
                                 "expect-dirty no\n"
                                 "frame-all\n"
                                 "screenshot " +
                                 shot.string() +
                                 "\n"
                                 "quit\n";
      const auto r = run_script(dir, script);
      INFO(r.output);
      REQUIRE(r.exit_code == 0);
      // What the same edits give through core's API.
      Graph expected = orig.graph;
      NodeInstance& n =
          expected.add_node("ed_probe", "core.Sink", json{{"format", "csv"}, {"keep_payloads", 3}});
      n.ui = json{{"pos", json::array({300, 700})}};
      expected.add_link(from, "ed_probe.in");
      LoadResult back = load_and_validate(saved);
      // No problem the original does not have (a graph may use node types this build lacks).
      std::set<std::string> known;
      for (const auto& p : load_and_validate(g).problems) known.insert(p.json_path + p.message);
      for (const auto& p : back.problems)
        if (!known.count(p.json_path + p.message)) FAIL_CHECK(p.str());
      CHECK(resolve_paths(strip_ui(graph_to_json(back.graph)), dir) ==
            resolve_paths(strip_ui(graph_to_json(expected)), g.parent_path()));
      CHECK(back.graph.find_node("ed_probe")->ui == n.ui);
      // Save -> load -> save is byte-identical, as the CLI promises.
      CHECK(graph_to_json_text(back.graph) == test::read_text(saved));
      // The positions the file had are kept.
      for (const auto& on : orig.graph.nodes())
        if (on.ui.contains("pos")) CHECK(back.graph.find_node(on.id)->ui["pos"] == on.ui["pos"]);
      check_screenshot(shot);
    }
  }
}

TEST_CASE("a link core refuses is refused in the editor with core's reason", "[editor][gl]") {
  REQUIRE_DISPLAY();
  const fs::path dir = test::temp_dir("editor_gl_refused");
  const fs::path graph = test::source_dir() / "graphs/diamond_demo.json";
  // Core's verdict on the same graph.
  LoadResult lr = load_graph(graph);
  lr.graph.add_node("k", "core.Constant");
  const ConnectCheck type_clash = lr.graph.can_connect({"k", "out"}, {"triple", "in"});
  const ConnectCheck taken = lr.graph.can_connect({"k", "out"}, {"add", "a"});
  const ConnectCheck cycle = lr.graph.can_connect({"add", "sum"}, {"triple", "in"});
  REQUIRE_FALSE(type_clash.ok);
  REQUIRE_FALSE(cycle.ok);
  const fs::path shot = dir / "refused.png";
  const auto r = run_script(dir, "open " + graph.string() +
                                     "\nadd-node core.Constant 40 320 as k\n"
                                     "expect-fail link k.out triple.in\n"
                                     "expect-fail link add.sum triple.in\n"
                                     "drag-link k.out triple.in\nframes 2\nscreenshot " +
                                     shot.string() +
                                     "\nexpect-fail release\n"
                                     "expect-links 5\nquit\n");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("refused as expected: " + type_clash.reason));
  CHECK_THAT(r.output, Catch::Contains("refused as expected: " + cycle.reason));
  CHECK_THAT(r.output, Catch::Contains("link k.out -> triple.in refused: " + type_clash.reason));
  (void)taken;
  check_screenshot(shot);
}

TEST_CASE("unsaved work survives a crash through the recovery file", "[editor][gl]") {
  REQUIRE_DISPLAY();
  const fs::path dir = test::temp_dir("editor_gl_recovery");
  const fs::path graph = test::source_dir() / "graphs/diamond_demo.json";
  auto r1 = run_script(dir, "open " + graph.string() +
                                "\nadd-node core.Sink 700 300 as rescued\nlink add.sum rescued.in\n"
                                "autosave-now\ncrash\n");
  INFO(r1.output);
  REQUIRE(r1.exit_code == 70);
  REQUIRE(fs::exists(dir / "state" / "recovery.json"));
  const fs::path out = dir / "rescued.json";
  auto r2 =
      run_script(dir, "frames 2\nrecover\nexpect-nodes 6\nexpect-links 6\nexpect-dirty yes\nsave " +
                          out.string() + "\nquit\n");
  INFO(r2.output);
  REQUIRE(r2.exit_code == 0);
  LoadResult back = load_and_validate(out);
  CHECK(back.ok());
  CHECK(back.graph.find_node("rescued"));
  CHECK_FALSE(fs::exists(dir / "state" / "recovery.json"));  // saved: no longer needed
  // Recent files remember the save.
  CHECK_THAT(test::read_text(dir / "state" / "recent.json"), Catch::Contains("rescued.json"));
  // Nothing to recover now; a dirty close asks first.
  auto r3 = run_script(dir, "expect-fail recover\nopen " + graph.string() +
                                "\nadd-node core.Sink as s2\nexpect-fail close\nquit\n");
  INFO(r3.output);
  CHECK(r3.exit_code == 0);
}

TEST_CASE("procedure mode locks the graph and runs it", "[editor][gl]") {
  REQUIRE_DISPLAY();
  const fs::path dir = test::temp_dir("editor_gl_procedure");
  const fs::path graph = test::source_dir() / "graphs/diamond_demo.json";
  const fs::path shot = dir / "procedure.png";
  auto r = run_script(dir,
                      "expect-fail add-node core.Sink as x\nexpect-fail set-param numbers count 3\n"
                      "run live 5\nwait-run 30\nexpect-state sums done\nscreenshot " +
                          shot.string() + "\nquit\n",
                      "--procedure " + test::shell_quote(graph.string()));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Catch::Contains("locked"));
  check_screenshot(shot);
}
