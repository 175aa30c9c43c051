// The `cathflow` command line: the malformed-graph corpus, list-nodes --json, run with --set,
// --out and --report, dot, exit codes.
#include <signal.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "core/graph/node.hpp"
#include "support/process.hpp"
#include "support/test_support.hpp"

using namespace cathflow::test;
using json = nlohmann::ordered_json;

namespace {
std::filesystem::path bad_dir() {
  return source_dir() / "tests/core/graph/bad_graphs";
}
}  // namespace

TEST_CASE("every malformed graph gives exit 2 and its message from validate and run") {
  const json expected = json::parse(read_text(bad_dir() / "expected.json"));
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(bad_dir())) {
    const std::string name = e.path().filename().string();
    if (name == "expected.json") continue;
    ++files;
    INFO(name);
    REQUIRE(expected.contains(name));
    for (const char* cmd : {"validate", "run"}) {
      auto out_dir = temp_dir("cli_bad_" + name);
      const std::string extra =
          std::string(cmd) == "run" ? " --out " + shell_quote(out_dir.string()) : "";
      auto r = cathflow_cli(std::string(cmd) + " " + shell_quote(e.path().string()) + extra);
      INFO(cmd << " output:\n" << r.output);
      REQUIRE(r.exit_code == 2);
      for (const auto& frag : expected[name])
        REQUIRE_THAT(r.output, Catch::Contains(frag.get<std::string>()));
      REQUIRE(r.output.find(e.path().string()) != std::string::npos);              // names the file
      if (std::string(cmd) == "run") REQUIRE(std::filesystem::is_empty(out_dir));  // nothing ran
    }
  }
  REQUIRE(files >= 25);
  REQUIRE(files == static_cast<int>(expected.size()) - 1);
}

TEST_CASE("list-nodes --json lists every node with the documented keys") {
  auto r = run_command(shell_quote((binary_dir() / "bin/cathflow").string()) +
                       " list-nodes --json 2>/dev/null");
  REQUIRE(r.exit_code == 0);
  const json arr = json::parse(r.output);
  REQUIRE(arr.is_array());
  REQUIRE(arr.size() >= 7);
  bool counter = false;
  for (const auto& n : arr) {
    for (const char* k : {"type", "category", "version", "doc", "inputs", "outputs", "params"})
      REQUIRE(n.contains(k));
    for (const auto& i : n["inputs"])
      for (const char* k : {"name", "type", "policy", "doc"}) REQUIRE(i.contains(k));
    for (const auto& o : n["outputs"])
      for (const char* k : {"name", "type", "doc"}) REQUIRE(o.contains(k));
    for (const auto& p : n["params"])
      for (const char* k : {"name", "type", "default", "doc"}) REQUIRE(p.contains(k));
    if (n["type"] == "core.Counter") {
      counter = true;
      REQUIRE(n["category"] == "core");
      REQUIRE(n["params"][0]["name"] == "count");
      REQUIRE(n["params"][0]["min"] == 0);
    }
  }
  REQUIRE(counter);
}

TEST_CASE("run with --set, --out, --report and --threads") {
  auto dir = temp_dir("cli_run");
  const auto graph = dir / "g.json";
  std::ofstream(graph) << R"({"format": "cathflow-graph", "version": 1,
    "nodes": [{"id": "src", "type": "core.Counter", "params": {"count": 3}},
              {"id": "x", "type": "core.Scale"}, {"id": "sink", "type": "core.Sink", "params": {"format": "csv"}}],
    "links": [{"from": "src.out", "to": "x.in"}, {"from": "x.out", "to": "sink.in"}]})";
  auto r = cathflow_cli("run " + shell_quote(graph.string()) +
                        " --set src.count=4 --set x.factor=10 --out " +
                        shell_quote((dir / "out").string()) + " --report " +
                        shell_quote((dir / "report.json").string()) + " --threads 2");
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const std::string csv = read_text(dir / "out/sink.csv");
  REQUIRE(csv.rfind("seq,timestamp_ns,set_index,set_size,type,source,value\n", 0) == 0);
  REQUIRE(csv.find(",Int,x,\"30\"") != std::string::npos);
  const json rep = json::parse(read_text(dir / "report.json"));
  REQUIRE(rep["status"] == "ok");
  REQUIRE(rep["nodes"]["x"]["calls"] == 4);
  REQUIRE(rep["nodes"]["x"]["state"] == "done");

  auto bad_set = cathflow_cli("run " + shell_quote(graph.string()) + " --set src.count=many");
  REQUIRE(bad_set.exit_code == 2);
  REQUIRE_THAT(bad_set.output, Catch::Contains("--set src.count=many: param 'count' of node 'src' "
                                               "is int: expected an integer, found 'many'"));
  auto bad_node = cathflow_cli("run " + shell_quote(graph.string()) + " --set nope.count=1");
  REQUIRE(bad_node.exit_code == 2);
  REQUIRE_THAT(bad_node.output, Catch::Contains("has no node 'nope'; nodes are: src, x, sink"));
  auto bad_param = cathflow_cli("run " + shell_quote(graph.string()) + " --set src.cnt=1");
  REQUIRE(bad_param.exit_code == 2);
  REQUIRE_THAT(
      bad_param.output,
      Catch::Contains(
          "node 'src' (core.Counter) has no param 'cnt'; params are: count, start, step, batch"));
  auto range = cathflow_cli("run " + shell_quote(graph.string()) + " --set src.count=-1");
  REQUIRE(range.exit_code == 2);
  REQUIRE_THAT(range.output, Catch::Contains("expected a value in [0, 1e+12], found -1"));
}

TEST_CASE("a node failing at run time gives exit 3 and a report naming it") {
  auto dir = temp_dir("cli_fail");
  const auto graph = dir / "g.json";
  // core.Scale on a Float arriving through an Any output fails at run time with a clear message.
  std::ofstream(graph) << R"({"format": "cathflow-graph", "version": 1,
    "nodes": [{"id": "c", "type": "core.Constant", "params": {"value": 2.5}},
              {"id": "p", "type": "core.PassThrough"}, {"id": "x", "type": "core.Scale"}],
    "links": [{"from": "c.out", "to": "p.in"}, {"from": "p.out", "to": "x.in"}]})";
  auto r = cathflow_cli("run " + shell_quote(graph.string()) + " --report " +
                        shell_quote((dir / "r.json").string()));
  INFO(r.output);
  REQUIRE(r.exit_code == 3);
  REQUIRE_THAT(r.output,
               Catch::Contains("node 'x' failed: message from 'p' carries Float, expected Int"));
  const json rep = json::parse(read_text(dir / "r.json"));
  REQUIRE(rep["status"] == "error");
  REQUIRE(rep["failed_node"] == "x");
  REQUIRE(rep["nodes"]["x"]["state"] == "error");
}

TEST_CASE("dot prints Graphviz text; usage errors exit 2; --help exits 0") {
  auto dir = temp_dir("cli_dot");
  const auto graph = dir / "g.json";
  std::ofstream(graph) << R"({"format": "cathflow-graph", "version": 1,
    "nodes": [{"id": "src", "type": "core.Counter"}, {"id": "sink", "type": "core.Sink"}],
    "links": [{"from": "src.out", "to": "sink.in"}]})";
  auto r = cathflow_cli("dot " + shell_quote(graph.string()));
  REQUIRE(r.exit_code == 0);
  REQUIRE_THAT(r.output, Catch::Contains("digraph cathflow"));
  REQUIRE_THAT(r.output, Catch::Contains("\"src\" -> \"sink\" [label=\"out -> in (Int)\"]"));
  REQUIRE(cathflow_cli("frobnicate").exit_code == 2);
  REQUIRE(cathflow_cli("run").exit_code == 2);
  REQUIRE(cathflow_cli("run --help").exit_code == 0);
  REQUIRE(cathflow_cli("validate /nonexistent.json").exit_code == 2);
}

TEST_CASE("run --live: duration, drops in the report, SIGINT stops cleanly with the report") {
  auto dir = temp_dir("cli_live");
  const auto graph = dir / "live.json";
  std::ofstream(graph) << R"({"format": "cathflow-graph", "version": 1,
    "nodes": [{"id": "src", "type": "core.Counter", "params": {"count": 1000000000, "batch": 1}},
              {"id": "sink", "type": "core.Sink", "params": {"write": false}}],
    "links": [{"from": "src.out", "to": "sink.in", "policy": "drop_oldest", "capacity": 10}]})";
  const auto t0 = std::chrono::steady_clock::now();
  auto r = cathflow_cli("run " + shell_quote(graph.string()) + " --live --duration 1.6 --report " +
                        shell_quote((dir / "r.json").string()));
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  REQUIRE(secs < 5);
  REQUIRE_THAT(r.output, Catch::Contains("[live] src"));
  json rep = json::parse(read_text(dir / "r.json"));
  REQUIRE(rep["status"] == "ok");
  const auto& sink = rep["nodes"]["sink"];
  REQUIRE(sink["rate_hz"].get<double>() > 0);
  REQUIRE(sink.contains("latency_ms"));
  REQUIRE(sink["latency_ms"].contains("p99"));
  REQUIRE(sink["calls"].get<std::uint64_t>() + sink["inputs"]["in"]["drops"].get<std::uint64_t>() ==
          sink["messages_in"].get<std::uint64_t>());

  // SIGINT: clean stop, report written with status "stopped".
  Child c = start_cli({"run", graph.string(), "--live", "--report", (dir / "s.json").string()});
  REQUIRE(wait_until_blocks_signal(c.pid, SIGINT));  // the run has started
  std::this_thread::sleep_for(std::chrono::seconds(1));
  REQUIRE(::kill(c.pid, SIGINT) == 0);
  const ChildResult sig = wait_cli(c, 60);
  INFO(sig.output);
  REQUIRE(sig.exit_code == 0);
  rep = json::parse(read_text(dir / "s.json"));
  REQUIRE(rep["status"] == "stopped");

  auto bad = cathflow_cli("run " + shell_quote(graph.string()) + " --simulated");
  REQUIRE(bad.exit_code == 2);
  REQUIRE_THAT(bad.output, Catch::Contains("need --live"));
}

TEST_CASE(
    "run --set: a relative path resolves against the current directory, paths in the graph "
    "file against the graph's folder") {
  // report.PlanReport is the node with a path param it reads at configure time; a build of a
  // subset of the node folders (CATHFLOW_NODE_FOLDERS) may not have it.
  if (!cathflow::NodeRegistry::instance().find("report.PlanReport")) {
    WARN("skipped: this build has no nodes/report (CATHFLOW_NODE_FOLDERS)");
    return;
  }
  auto dir = temp_dir("cli_set_paths");
  std::filesystem::create_directories(dir / "graphs");
  std::filesystem::create_directories(dir / "shell");
  const auto graph = dir / "graphs" / "g.json";
  // report.PlanReport checks its truth file when it configures, naming the path it resolved.
  std::ofstream(graph) << R"({"format": "cathflow-graph", "version": 1,
    "nodes": [{"id": "r", "type": "report.PlanReport", "params": {"truth": "in_graph.json"}}],
    "links": []})";
  const std::string exe = shell_quote((binary_dir() / "bin" / "cathflow").string());
  const std::string in_shell = "cd " + shell_quote((dir / "shell").string()) + " && " + exe +
                               " run " + shell_quote(graph.string());
  auto from_graph = run_command(in_shell);
  INFO(from_graph.output);
  CHECK(from_graph.exit_code != 0);
  CHECK_THAT(from_graph.output,
             Catch::Contains((dir / "graphs" / "in_graph.json").lexically_normal().string()));
  auto from_set = run_command(in_shell + " --set r.truth=sub/typed.json");
  INFO(from_set.output);
  CHECK(from_set.exit_code != 0);
  CHECK_THAT(from_set.output,
             Catch::Contains((dir / "shell" / "sub" / "typed.json").lexically_normal().string()));
  CHECK(from_set.output.find((dir / "graphs" / "sub").string()) == std::string::npos);
  // An absolute path stays as it is.
  auto absolute =
      run_command(in_shell + " --set r.truth=" + shell_quote((dir / "elsewhere.json").string()));
  CHECK_THAT(absolute.output, Catch::Contains((dir / "elsewhere.json").string()));
}
