// Uses cathflow::core from an installed cathflow: builds a two-node graph and runs it.
#include <cstdio>

#include "core/graph/executor.hpp"

int main() {
  cathflow::Graph g;
  g.add_node("c", "core.Counter", cathflow::json{{"count", 5}});
  g.add_node("s", "core.Sink", cathflow::json{{"write", false}});
  g.add_link("c.out", "s.in");
  auto r = cathflow::run_graph(g);
  if (r.status != cathflow::RunStatus::Ok) return 1;
  std::printf("consumer: ran %llu messages\n",
              static_cast<unsigned long long>(r.node("s")->messages_in));
  return 0;
}
