// cathflow/core/nodes/basic_nodes.hpp — small general-purpose nodes, so graphs can be built and
// tested without devices or images: core.Counter, core.Constant, core.PassThrough, core.Scale,
// core.Add, core.Sleep, core.Sink.
//
// core.Sink is public here because tests and the C++ API read what it received.
#pragma once

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "core/graph/node.hpp"

namespace cathflow {

struct SinkRecord {
  std::uint64_t seq = 0;
  std::int64_t timestamp_ns = 0;
  std::int32_t set_index = -1;
  std::int32_t set_size = 0;
  std::string type;
  std::string source;
  std::string value;              // the value for Int, Float and String payloads, else empty
  const void* payload = nullptr;  // identity of the payload (fan-out shares it)
};

class SinkNode final : public Node {
 public:
  static NodeDecl declare();
  void configure(const Params& p) override;
  void process(Context& ctx) override;
  void finish(Context& ctx) override;
  /// Everything received so far, in arrival order.
  std::vector<SinkRecord> records() const;

 private:
  mutable std::mutex mutex_;
  std::vector<SinkRecord> records_;
  bool write_ = true;
  bool csv_ = false;
  std::size_t keep_ = 0;
  std::vector<std::shared_ptr<const void>> held_;  // keep payloads alive so identities stay unique
};

}  // namespace cathflow
