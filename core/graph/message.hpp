// cathflow/core/graph/message.hpp — the envelope every message travels in.
//
// A Message holds an immutable, shared payload (shared_ptr<const T>, never copied on fan-out),
// the payload's port type, a timestamp in nanoseconds (one clock domain per run), a sequence
// number, the id of the node that made it, and — for messages that belong to a finite set such
// as the 20 phases of a cine series — the set's id, the message's index in it and the set size.
//
// Correlation rule (DESIGN.md): a message a node emits in response to an input keeps that input's
// timestamp, sequence number and set membership. Context::emit does this by default.
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <typeindex>

#include "core/graph/port_types.hpp"

namespace cathflow {

struct SetInfo {
  std::uint64_t id = 0;     // which set (sources choose; unique per source and run)
  std::int32_t index = -1;  // position in the set, -1 when not part of a set
  std::int32_t size = 0;    // number of messages in the set, 0 when not part of a set

  bool in_set() const { return size > 0 && index >= 0; }
};

struct Message {
  std::shared_ptr<const void> payload;
  const PortType* type = nullptr;
  std::int64_t timestamp_ns = 0;
  std::uint64_t seq = 0;
  std::string_view source;  // id of the node that made it; points into the executor's node table
  SetInfo set;

  bool empty() const { return !payload; }
  std::string_view type_name() const { return type ? std::string_view(type->name) : "?"; }

  /// The payload as T; throws std::runtime_error naming both types when it is not a T.
  template <class T>
  std::shared_ptr<const T> as() const {
    const PortType* want = port_type_of<T>();
    if (type == nullptr || want == nullptr || type->cpp_type != want->cpp_type) {
      throw std::runtime_error("message from '" + std::string(source) + "' carries " +
                               std::string(type_name()) + ", expected " +
                               (want ? want->name : std::string(typeid(T).name())));
    }
    return std::static_pointer_cast<const T>(payload);
  }
};

/// Makes the payload part of a message from a value of a registered port type.
template <class T>
Message make_message(std::shared_ptr<const T> value) {
  Message m;
  m.type = port_type_of<T>();
  if (m.type == nullptr)
    throw std::logic_error(std::string("make_message: C++ type ") + typeid(T).name() +
                           " is not a registered port type");
  m.payload = std::move(value);
  return m;
}

}  // namespace cathflow
