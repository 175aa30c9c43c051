// cathflow/core/graph/port_types.hpp — the registry of port types.
//
// A port type has a stable name (used in graph JSON, `list-nodes` and the editor), a doc line, a
// colour for the editor and the C++ payload type it carries. Payloads travel as
// shared_ptr<const T>. Register a type once with CATHFLOW_REGISTER_PORT_TYPE(T, "Name", "doc", rgb)
// in a .cpp file; look it up by name or by C++ type.
//
// The special type "Any" accepts every payload on an input (generic sinks, pass-throughs); an
// output of type "Any" may feed any input and is type-checked when the message arrives.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <typeindex>
#include <vector>

namespace cathflow {

struct PortType {
  std::string name;
  std::string doc;
  std::type_index cpp_type;
  std::uint32_t color_rgb = 0x808080;  // 0xRRGGBB, for the editor
};

inline constexpr std::string_view kAnyPortType = "Any";

class PortTypeRegistry {
 public:
  static PortTypeRegistry& instance();

  /// Registers a type; a second registration of the same name with the same C++ type is a no-op,
  /// with another C++ type it throws std::logic_error (a programming error).
  const PortType& add(std::string name, std::string doc, std::type_index cpp_type,
                      std::uint32_t color_rgb);
  const PortType* find(std::string_view name) const;
  const PortType* find(std::type_index cpp_type) const;
  /// All types, sorted by name.
  std::vector<const PortType*> all() const;
  /// True when an output of type `from` may be linked to an input of type `to`.
  static bool compatible(std::string_view from, std::string_view to);

 private:
  PortTypeRegistry();
  struct Impl;
  Impl* impl_;
};

template <class T>
const PortType* port_type_of() {
  return PortTypeRegistry::instance().find(std::type_index(typeid(T)));
}

namespace detail {
struct PortTypeRegistrar {
  PortTypeRegistrar(const char* name, const char* doc, std::type_index t, std::uint32_t rgb) {
    PortTypeRegistry::instance().add(name, doc, t, rgb);
  }
};
}  // namespace detail

}  // namespace cathflow

#define CATHFLOW_PT_CONCAT2(a, b) a##b
#define CATHFLOW_PT_CONCAT(a, b) CATHFLOW_PT_CONCAT2(a, b)
#define CATHFLOW_REGISTER_PORT_TYPE(T, NAME, DOC, RGB)                   \
  static const ::cathflow::detail::PortTypeRegistrar CATHFLOW_PT_CONCAT( \
      cathflow_port_type_, __COUNTER__)(NAME, DOC, std::type_index(typeid(T)), RGB)
