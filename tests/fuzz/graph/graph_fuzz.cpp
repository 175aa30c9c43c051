// libFuzzer target: the graph JSON loader and validator (core/graph/graph_io). Any text must load
// with problems or without — never crash, hang, leak or throw. A graph that loads is validated,
// saved to text and loaded again: the round trip must be stable (save -> load -> save identical).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/graph/graph_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  cathflow::LoadResult r = cathflow::graph_from_json_text(text, "fuzz.json");
  if (!r.ok()) return 0;
  (void)r.graph.validate();
  (void)r.graph.dump_dot();
  const std::string saved = cathflow::graph_to_json_text(r.graph);
  cathflow::LoadResult again = cathflow::graph_from_json_text(saved, "fuzz-again.json");
  if (!again.ok() || cathflow::graph_to_json_text(again.graph) != saved) std::abort();
  return 0;
}
