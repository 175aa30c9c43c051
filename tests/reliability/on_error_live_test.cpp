// tests/reliability/on_error_live_test.cpp — a node that throws on every 100th message in a LIVE
// graph (simulated clock): the per-node `on_error` param decides. `skip`: every failure is
// counted on that node, shown in its state/message while the run goes on (progress snapshots)
// and in the run report; the message is dropped and the run completes. `stop` (the default): the
// run stops cleanly at the first failure with status error naming the node, its message in the
// report, the sources stopped.
#include <catch2/catch.hpp>
#include <mutex>
#include <stdexcept>

#include "core/graph/executor.hpp"
#include "core/graph/node.hpp"

using namespace cathflow;

namespace {

class Beats final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.Beats", "Emits 0..count-1 at 1 kHz of run-clock time.")
        .source()
        .output("out", "Int", "the integers; timestamp i ms")
        .param(ParamDecl::integer("count", 1000, "how many").range(0, 1e9));
  }
  void configure(const Params& p) override { n_ = p.get_int("count"); }
  bool generate(Context& ctx) override {
    if (i_ >= n_) return false;
    ctx.emit("out", std::make_shared<const std::int64_t>(i_),
             EmitMeta{i_ * 1'000'000, static_cast<std::uint64_t>(i_), {}});
    return ++i_ < n_;
  }

 private:
  std::int64_t n_ = 0, i_ = 0;
};
CATHFLOW_REGISTER_NODE(Beats);

class EveryHundredth final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("reliability.EveryHundredth",
                    "Forwards integers; throws on every 100th message (values 99, 199, ...).")
        .input("in", "Int", "integers")
        .output("out", "Int", "the same integers, except the ones it failed on");
  }
  void process(Context& ctx) override {
    const auto v = *ctx.in<std::int64_t>("in");
    if (v % 100 == 99) throw std::runtime_error("simulated fault at message " + std::to_string(v));
    ctx.emit("out", ctx.input("in"));
  }
};
CATHFLOW_REGISTER_NODE(EveryHundredth);

Graph make_graph(std::int64_t count, const char* on_error) {
  Graph g;
  g.add_node("src", "reliability.Beats", json{{"count", count}});
  g.add_node("flaky", "reliability.EveryHundredth", json{{"on_error", on_error}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("src.out", "flaky.in");
  g.add_link("flaky.out", "sink.in");
  return g;
}

RunOptions live_options(std::vector<NodeReport>* seen, std::mutex* m) {
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  o.progress_interval = std::chrono::milliseconds(5);
  o.on_progress = [seen, m](const std::vector<NodeReport>& rs) {
    std::lock_guard l(*m);
    for (const auto& r : rs)
      if (r.id == "flaky") seen->push_back(r);
  };
  return o;
}
}  // namespace

TEST_CASE(
    "live graph, on_error = skip: each 100th-message failure is counted on the node, "
    "shown, and the run goes on",
    "[reliability][on_error]") {
  std::vector<NodeReport> seen;
  std::mutex m;
  const std::int64_t count = 200000;  // long enough for progress snapshots during the run
  Executor ex(make_graph(count, "skip"), live_options(&seen, &m));
  const RunResult r = ex.run();
  INFO(r.message);
  REQUIRE(r.status == RunStatus::Ok);
  const NodeReport* f = r.node("flaky");
  REQUIRE(f != nullptr);
  CHECK(f->errors == static_cast<std::uint64_t>(count / 100));
  CHECK(f->state == NodeState::Warning);
  CHECK_THAT(f->message, Catch::Contains("2000 error(s) skipped") &&
                             Catch::Contains("simulated fault at message"));
  CHECK(r.node("sink")->messages_in == static_cast<std::uint64_t>(count - count / 100));
  CHECK(r.to_json()["nodes"]["flaky"]["errors"] == count / 100);
  // While the run was going, the progress snapshots already showed errors on that node.
  std::lock_guard l(m);
  bool shown_while_running = false;
  for (const auto& s : seen)
    if (s.errors > 0 && s.errors < static_cast<std::uint64_t>(count / 100))
      shown_while_running = true;
  CHECK(shown_while_running);
}

TEST_CASE(
    "live graph, on_error = stop: the first failure stops the run cleanly and names the "
    "node",
    "[reliability][on_error]") {
  std::vector<NodeReport> seen;
  std::mutex m;
  const std::int64_t count = 200000;
  Executor ex(make_graph(count, "stop"), live_options(&seen, &m));
  const RunResult r = ex.run();
  REQUIRE(r.status == RunStatus::Error);
  CHECK(r.failed_node == "flaky");
  CHECK_THAT(r.message, Catch::StartsWith("node 'flaky' failed: simulated fault at message 99"));
  const NodeReport* f = r.node("flaky");
  REQUIRE(f != nullptr);
  CHECK(f->state == NodeState::Error);
  CHECK(f->errors == 1);  // a serial node: nothing else ran on it after the failure
  // Stopped early: the source did not run to its end, the sink got what passed before.
  CHECK(r.node("sink")->messages_in >= 99);
  CHECK(r.node("sink")->messages_in < static_cast<std::uint64_t>(count - count / 100));
  const json rep = r.to_json();
  CHECK(rep["status"] == "error");
  CHECK(rep["failed_node"] == "flaky");
  CHECK(rep["nodes"]["flaky"]["errors"] == 1);
}
