// Graph files: round trip, atomic save, ui kept, relative paths, upgrades.
#include "core/graph/graph_io.hpp"

#include <sys/stat.h>

#include <catch2/catch.hpp>
#include <fstream>

#include "core/graph/executor.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using cathflow::test::read_text;

namespace {
const char* kGraph = R"({
  "format": "cathflow-graph",
  "version": 1,
  "doc": "a small graph",
  "nodes": [
    {"id": "reader", "type": "core.Counter", "params": {"step": 2, "count": 5}, "ui": {"pos": [40, 80], "collapsed": false}},
    {"id": "x", "type": "core.Scale", "params": {"factor": 3}, "doc": "triples"},
    {"id": "sink", "type": "core.Sink"}
  ],
  "links": [{"from": "reader.out", "to": "x.in"}, {"from": "x.out", "to": "sink.in", "policy": "queue"}],
  "meta": {"author": "test"}
})";
}

TEST_CASE("save -> load -> save is byte-identical, keeps ui, doc, order and link policy") {
  auto dir = test::temp_dir("graph_io_roundtrip");
  auto r = graph_from_json_text(kGraph, dir / "in.json");
  REQUIRE(r.ok());
  REQUIRE(r.graph.validate().empty());
  save_graph(r.graph, dir / "a.json");
  auto r2 = load_graph(dir / "a.json");
  REQUIRE(r2.ok());
  save_graph(r2.graph, dir / "b.json");
  const std::string a = read_text(dir / "a.json"), b = read_text(dir / "b.json");
  REQUIRE(a == b);
  // Stable, diff-friendly: one line per node and per link, params in their given order.
  REQUIRE(
      a.find(
          R"({"id": "reader", "type": "core.Counter", "params": {"step": 2, "count": 5}, "ui": {"pos": [40, 80], "collapsed": false}})") !=
      std::string::npos);
  REQUIRE(a.find(R"({"from": "x.out", "to": "sink.in", "policy": "queue"})") != std::string::npos);
  REQUIRE(a.find(R"("doc": "a small graph")") != std::string::npos);
  REQUIRE(a.find(R"("doc": "triples")") != std::string::npos);
  REQUIRE(a.find(R"("meta": {"author": "test"})") != std::string::npos);
  REQUIRE(a.back() == '\n');
}

TEST_CASE("a graph built in code saves and loads back equal") {
  Graph g;
  g.add_node("c", "core.Counter", json{{"count", 3}}).ui = json{{"pos", {1, 2}}};
  g.add_node("s", "core.Sink");
  g.add_link("c.out", "s.in");
  const std::string text = graph_to_json_text(g);
  auto r = graph_from_json_text(text, "x.json");
  REQUIRE(r.ok());
  REQUIRE(graph_to_json_text(r.graph) == text);
  REQUIRE(r.graph.nodes()[0].ui["pos"][1] == 2);
}

TEST_CASE("saving is atomic: a failed save leaves the old file intact and no temporary") {
  auto dir = test::temp_dir("graph_io_atomic");
  auto r = graph_from_json_text(kGraph, dir / "g.json");
  save_graph(r.graph, dir / "g.json");
  const std::string before = read_text(dir / "g.json");
  // Make the folder read-only: creating the temporary file fails (unless we are root, in which
  // case chmod does not stop us; then check a missing folder instead).
  ::chmod(dir.c_str(), 0500);
  const bool can_still_write = ::access(dir.c_str(), W_OK) == 0;
  ::chmod(dir.c_str(), 0700);
  if (!can_still_write) {
    ::chmod(dir.c_str(), 0500);
    REQUIRE_THROWS_WITH(save_graph(r.graph, dir / "g.json"),
                        Catch::Contains((dir / "g.json").string()));
    ::chmod(dir.c_str(), 0700);
  }
  REQUIRE_THROWS_WITH(save_graph(r.graph, dir / "missing" / "g.json"),
                      Catch::Contains("cannot write"));
  REQUIRE(read_text(dir / "g.json") == before);
  for (auto& e : std::filesystem::directory_iterator(dir))
    REQUIRE(e.path().filename().string().find(".tmp.") == std::string::npos);
}

TEST_CASE("relative path params resolve against the graph file's folder") {
  NodeDecl d("test.PathNode", "");
  d.params.push_back(ParamDecl::path("path", "", "a path"));
  Params p(d, json{{"path", "data/cine"}}, "/srv/graphs");
  REQUIRE(p.get_path("path") == std::filesystem::path("/srv/graphs/data/cine"));
  Params abs(d, json{{"path", "/abs/x"}}, "/srv/graphs");
  REQUIRE(abs.get_path("path") == std::filesystem::path("/abs/x"));
  Graph g;
  g.set_file("/srv/graphs/procedure.json");
  REQUIRE(g.base_dir() == std::filesystem::path("/srv/graphs"));
}

TEST_CASE("a version-0 file is upgraded by the explicit step") {
  const auto fx = test::source_dir() / "tests/core/graph/fixtures";
  auto r = load_graph(fx / "v0_graph.json");
  REQUIRE(r.ok());
  REQUIRE(r.file_version == 0);
  REQUIRE(r.graph.validate().empty());
  REQUIRE(graph_to_json_text(r.graph) == read_text(fx / "v0_graph_upgraded.json"));
  REQUIRE(graph_upgrade_steps().front().from_version == 0);
}

TEST_CASE("unreadable files are a problem, not an exception") {
  auto r = load_graph("/nonexistent/graph.json");
  REQUIRE_FALSE(r.ok());
  REQUIRE(r.problems[0].str().find("/nonexistent/graph.json: cannot open graph file") == 0);
}

TEST_CASE("a graph's run section round-trips and gives the default run options") {
  const std::string text = R"({
  "format": "cathflow-graph",
  "version": 1,
  "run": {"live": true, "clock": "simulated", "duration_s": 4.5, "threads": 2},
  "nodes": [{"id": "c", "type": "core.Counter", "params": {}}],
  "links": []
})";
  auto r = graph_from_json_text(text, "run.json");
  REQUIRE(r.problems.empty());
  const RunOptions o = run_options_of(r.graph);
  REQUIRE(o.live);
  REQUIRE(o.clock == ClockKind::Simulated);
  REQUIRE(o.duration_s == 4.5);
  REQUIRE(o.threads == 2);
  auto back = graph_from_json_text(graph_to_json_text(r.graph), "run.json");
  REQUIRE(back.problems.empty());
  REQUIRE(graph_to_json_text(back.graph) == graph_to_json_text(r.graph));
  REQUIRE_THAT(graph_to_json_text(r.graph), Catch::Contains("\"run\""));
  // Without a section: a batch run.
  Graph g;
  REQUIRE_FALSE(run_options_of(g).live);
}

TEST_CASE("a bad run section is a problem naming the field, what was expected and found") {
  auto with = [](const std::string& run) {
    return graph_from_json_text(R"({"format": "cathflow-graph", "version": 1, "run": )" + run +
                                    R"(, "nodes": [], "links": []})",
                                "bad_run.json");
  };
  auto r = with(R"({"clock": "fast", "live": true})");
  REQUIRE(r.problems.size() == 1);
  REQUIRE(r.problems[0].json_path == "/run/clock");
  REQUIRE_THAT(r.problems[0].str(), Catch::Contains("bad_run.json") &&
                                        Catch::Contains("\"realtime\" or \"simulated\"") &&
                                        Catch::Contains("\"fast\""));
  r = with(R"({"live": "yes"})");
  REQUIRE(r.problems.size() == 1);
  REQUIRE_THAT(r.problems[0].str(), Catch::Contains("run.live") && Catch::Contains("string"));
  r = with(R"({"duration_s": -1, "live": true})");
  REQUIRE(r.problems.size() == 1);
  REQUIRE(r.problems[0].json_path == "/run/duration_s");
  r = with(R"({"speed": 2})");
  REQUIRE(r.problems.size() == 1);
  REQUIRE_THAT(r.problems[0].str(), Catch::Contains("unknown key 'speed'"));
  r = with(R"({"duration_s": 3})");
  REQUIRE(r.problems.size() == 1);
  REQUIRE_THAT(r.problems[0].str(), Catch::Contains("live runs only"));
  r = with("[1]");
  REQUIRE(r.problems.size() == 1);
  REQUIRE(r.problems[0].json_path == "/run");
}
