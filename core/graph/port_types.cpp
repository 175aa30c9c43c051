// The port type registry.
#include "core/graph/port_types.hpp"

#include <algorithm>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <unordered_map>

namespace cathflow {

struct PortTypeRegistry::Impl {
  mutable std::mutex mutex;
  std::map<std::string, std::unique_ptr<PortType>, std::less<>> by_name;
  std::unordered_map<std::type_index, const PortType*> by_type;
};

PortTypeRegistry::PortTypeRegistry() : impl_(new Impl) {}

PortTypeRegistry& PortTypeRegistry::instance() {
  static PortTypeRegistry registry;  // never destroyed before static registrations that use it
  return registry;
}

const PortType& PortTypeRegistry::add(std::string name, std::string doc, std::type_index cpp_type,
                                      std::uint32_t color_rgb) {
  std::lock_guard lock(impl_->mutex);
  if (auto it = impl_->by_name.find(name); it != impl_->by_name.end()) {
    if (it->second->cpp_type != cpp_type)
      throw std::logic_error("port type '" + name + "' registered twice with different C++ types");
    return *it->second;
  }
  auto pt = std::make_unique<PortType>(PortType{name, std::move(doc), cpp_type, color_rgb});
  const PortType* raw = pt.get();
  impl_->by_name.emplace(std::move(name), std::move(pt));
  impl_->by_type.emplace(cpp_type, raw);
  return *raw;
}

const PortType* PortTypeRegistry::find(std::string_view name) const {
  std::lock_guard lock(impl_->mutex);
  auto it = impl_->by_name.find(name);
  return it == impl_->by_name.end() ? nullptr : it->second.get();
}

const PortType* PortTypeRegistry::find(std::type_index cpp_type) const {
  std::lock_guard lock(impl_->mutex);
  auto it = impl_->by_type.find(cpp_type);
  return it == impl_->by_type.end() ? nullptr : it->second;
}

std::vector<const PortType*> PortTypeRegistry::all() const {
  std::lock_guard lock(impl_->mutex);
  std::vector<const PortType*> r;
  for (auto& [n, p] : impl_->by_name) r.push_back(p.get());
  return r;
}

bool PortTypeRegistry::compatible(std::string_view from, std::string_view to) {
  return from == to || to == kAnyPortType || from == kAnyPortType;
}

}  // namespace cathflow
