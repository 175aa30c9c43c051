// Node types used only by the core tests (registered from test_nodes_support.cpp).
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <vector>

#include "core/graph/node.hpp"

namespace cathflow::test {

/// test.ConcurrencyProbe: the most firings seen running at once (reset before a run).
extern std::atomic<int> g_probe_max;
// How many distinct threads ran the last test.ParallelSource run's parallel_for bodies.
extern std::atomic<int> g_source_threads;

/// test.SetCollector: collects a whole set of Int and records each firing.
class SetCollector final : public Node {
 public:
  static NodeDecl declare();
  void process(Context& ctx) override;
  std::vector<std::vector<std::int64_t>> firings() const {
    std::lock_guard l(m_);
    return firings_;
  }

 private:
  mutable std::mutex m_;
  std::vector<std::vector<std::int64_t>> firings_;
};

}  // namespace cathflow::test
