// examples/build_and_run.cpp — building and running a pipeline in C++ instead of JSON.
//
// The graph is the same model the JSON files and the editor use: add nodes by type id, link
// "node.output" to "node.input" (links are checked as they are made), run it, read the report.
// This one is a diamond: one counter feeds two branches whose results meet again, matched by
// sequence number, at an adder.
#include <cstdio>

#include "core/graph/executor.hpp"
#include "core/graph/graph_io.hpp"
#include "core/nodes/basic_nodes.hpp"

int main() {
  using namespace cathflow;
  Graph g;
  g.add_node("numbers", "core.Counter", json{{"count", 100}});
  g.add_node("triple", "core.Scale", json{{"factor", 3}});
  g.add_node("double", "core.Scale", json{{"factor", 2}});
  g.add_node("add", "core.Add");
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("numbers.out", "triple.in");
  g.add_link("numbers.out", "double.in");
  g.add_link("triple.out", "add.a");
  g.add_link("double.out", "add.b");
  g.add_link("add.sum", "sink.in");

  // A link the model refuses, with its reason:
  if (auto c = g.can_connect({"numbers", "out"}, {"add", "a"}); !c)
    std::printf("refused as expected: %s\n", c.reason.c_str());

  RunOptions options;
  options.threads = 2;
  Executor ex(g, options);
  RunResult r = ex.run();
  if (r.status != RunStatus::Ok) {
    std::fprintf(stderr, "run failed: %s\n", r.message.c_str());
    return 1;
  }
  long long sum = 0;
  for (const SinkRecord& rec : dynamic_cast<SinkNode*>(ex.node("sink"))->records())
    sum += std::stoll(rec.value);
  std::printf("sum of 3x+2x over 0..99 = %lld\n", sum);
  for (const NodeReport& n : r.nodes)
    std::printf("  %-8s %-13s %-5s calls=%llu in=%llu out=%llu total=%.3f ms\n", n.id.c_str(),
                n.type.c_str(), std::string(to_string(n.state)).c_str(),
                static_cast<unsigned long long>(n.calls),
                static_cast<unsigned long long>(n.messages_in),
                static_cast<unsigned long long>(n.messages_out), n.time_ms_total);
  // The same graph as JSON, exactly as `cathflow run` reads it:
  std::printf("%s", graph_to_json_text(g).c_str());
  return 0;
}
