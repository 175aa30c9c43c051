// tests/reliability/sigterm_test.cpp — SIGTERM (and SIGINT) during a batch run of the CLI: the run
// stops cleanly and promptly, exits 4, writes the --report with status "stopped" (and the signal),
// and leaves the outputs it wrote complete (no temporary files, every line of the sink's file a
// whole JSON record).
#include <signal.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <string>
#include <thread>

#include "core/graph/graph.hpp"
#include "core/graph/graph_io.hpp"
#include "reliability/reliability_support.hpp"
#include "support/test_support.hpp"

namespace fs = std::filesystem;
using namespace cathflow;
using namespace cathflow::test;

namespace {
// 100000 integers through a 20 ms-per-message node: minutes of work, so the signal lands mid-run.
fs::path write_slow_graph(const fs::path& dir) {
  const std::string text = R"({
  "format": "cathflow-graph",
  "version": 1,
  "nodes": [
    {"id": "count", "type": "core.Counter", "params": {"count": 100000, "batch": 1}},
    {"id": "slow", "type": "core.Sleep", "params": {"ms": 20}},
    {"id": "sink", "type": "core.Sink", "params": {}}
  ],
  "links": [
    {"from": "count.out", "to": "slow.in"},
    {"from": "slow.out", "to": "sink.in"}
  ]
}
)";
  const fs::path g = dir / "slow.json";
  write_file_atomic(g, text);
  return g;
}

void check_stopped_by(int sig) {
  const fs::path dir = temp_dir(sig == SIGTERM ? "reliability_sigterm" : "reliability_sigint");
  const fs::path g = write_slow_graph(dir);
  const fs::path out = dir / "out", report = dir / "report.json";
  Child c = start_cli({"run", g.string(), "--out", out.string(), "--report", report.string()});
  REQUIRE(wait_until_blocks_signal(c.pid, sig));                // the run has started
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // well into the run
  const auto t0 = std::chrono::steady_clock::now();
  REQUIRE(::kill(c.pid, sig) == 0);
  const ChildResult r = wait_cli(c, 60);
  const double stop_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(r.output);
  CHECK(r.exit_code == 4);
  CHECK(r.output.find("stopped on request") != std::string::npos);
  CHECK(stop_s < 10.0);  // generous: a prompt stop, not the minutes the run would take
  REQUIRE(fs::exists(report));
  const json rep = json::parse(read_text(report));
  CHECK(rep.at("status") == "stopped");
  CHECK(rep.at("signal") == sig);
  CHECK(rep.at("nodes").contains("sink"));
  CHECK(temporaries(dir).empty());
  // What the sink wrote (if anything) is whole: every line parses, and there are fewer than the
  // 100000 messages the run would have made.
  if (fs::exists(out / "sink.jsonl")) {
    std::ifstream f(out / "sink.jsonl");
    std::string line;
    std::size_t n = 0;
    while (std::getline(f, line)) {
      CHECK_NOTHROW(json::parse(line));
      ++n;
    }
    CHECK(n < 100000);
  }
}
}  // namespace

TEST_CASE("SIGTERM during a batch run stops it cleanly with a stopped report", "[reliability]") {
  check_stopped_by(SIGTERM);
}

TEST_CASE("SIGINT during a batch run stops it cleanly with a stopped report", "[reliability]") {
  check_stopped_by(SIGINT);
}
