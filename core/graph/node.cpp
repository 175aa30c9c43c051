// Node declarations, parameters, the Context helpers and the node registry.
#include "core/graph/node.hpp"

#include <algorithm>
#include <map>
#include <mutex>
#include <stdexcept>

namespace cathflow {

std::string_view to_string(InputPolicy p) {
  return p == InputPolicy::Queue ? "queue" : "latest";
}

std::optional<InputPolicy> input_policy_from_string(std::string_view s) {
  if (s == "queue") return InputPolicy::Queue;
  if (s == "latest") return InputPolicy::Latest;
  return std::nullopt;
}

std::string_view to_string(ParamType t) {
  switch (t) {
    case ParamType::Bool:
      return "bool";
    case ParamType::Int:
      return "int";
    case ParamType::Float:
      return "float";
    case ParamType::String:
      return "string";
    case ParamType::Path:
      return "path";
    case ParamType::Enum:
      return "enum";
    case ParamType::Vec3:
      return "vec3";
  }
  return "?";
}

// --- ParamDecl ---------------------------------------------------------------------------------

ParamDecl ParamDecl::boolean(std::string name, bool def, std::string doc) {
  return ParamDecl{std::move(name), ParamType::Bool, json(def), {}, {}, {}, {}, std::move(doc)};
}
ParamDecl ParamDecl::integer(std::string name, std::int64_t def, std::string doc) {
  return ParamDecl{std::move(name), ParamType::Int, json(def), {}, {}, {}, {}, std::move(doc)};
}
ParamDecl ParamDecl::real(std::string name, double def, std::string doc) {
  return ParamDecl{std::move(name), ParamType::Float, json(def), {}, {}, {}, {}, std::move(doc)};
}
ParamDecl ParamDecl::string(std::string name, std::string def, std::string doc) {
  return ParamDecl{std::move(name), ParamType::String, json(std::move(def)), {}, {}, {}, {},
                   std::move(doc)};
}
ParamDecl ParamDecl::path(std::string name, std::string def, std::string doc) {
  return ParamDecl{std::move(name), ParamType::Path, json(std::move(def)), {}, {}, {}, {},
                   std::move(doc)};
}
ParamDecl ParamDecl::choice(std::string name, std::string def, std::vector<std::string> choices,
                            std::string doc) {
  return ParamDecl{std::move(name),    ParamType::Enum, json(std::move(def)), {}, {}, {},
                   std::move(choices), std::move(doc)};
}
ParamDecl ParamDecl::vec3(std::string name, Vec3 def, std::string doc) {
  return ParamDecl{
      std::move(name), ParamType::Vec3, json::array({def.x, def.y, def.z}), {}, {}, {}, {},
      std::move(doc)};
}
ParamDecl&& ParamDecl::range(std::optional<double> lo, std::optional<double> hi) && {
  min = lo;
  max = hi;
  return std::move(*this);
}
ParamDecl&& ParamDecl::with_unit(std::string u) && {
  unit = std::move(u);
  return std::move(*this);
}

// --- NodeDecl ----------------------------------------------------------------------------------

NodeDecl::NodeDecl(std::string type_id, std::string doc_text)
    : type(std::move(type_id)), doc(std::move(doc_text)) {}

std::string NodeDecl::category() const {
  const auto dot = type.find('.');
  return dot == std::string::npos ? std::string() : type.substr(0, dot);
}

const InputDecl* NodeDecl::find_input(std::string_view name) const {
  for (auto& i : inputs)
    if (i.name == name) return &i;
  return nullptr;
}
const OutputDecl* NodeDecl::find_output(std::string_view name) const {
  for (auto& o : outputs)
    if (o.name == name) return &o;
  return nullptr;
}
const ParamDecl* NodeDecl::find_param(std::string_view name) const {
  for (auto& p : params)
    if (p.name == name) return &p;
  return nullptr;
}
int NodeDecl::input_index(std::string_view name) const {
  for (std::size_t i = 0; i < inputs.size(); ++i)
    if (inputs[i].name == name) return static_cast<int>(i);
  return -1;
}
int NodeDecl::output_index(std::string_view name) const {
  for (std::size_t i = 0; i < outputs.size(); ++i)
    if (outputs[i].name == name) return static_cast<int>(i);
  return -1;
}

namespace {
// The fields every input builder sets; each builder adds its own.
InputDecl make_input(std::string name, std::string port_type, std::string doc_text,
                     InputPolicy policy) {
  InputDecl d;
  d.name = std::move(name);
  d.type = std::move(port_type);
  d.doc = std::move(doc_text);
  d.policy = policy;
  return d;
}
}  // namespace

NodeDecl&& NodeDecl::input(std::string name, std::string port_type, std::string doc_text,
                           InputPolicy policy) && {
  inputs.push_back(make_input(std::move(name), std::move(port_type), std::move(doc_text), policy));
  return std::move(*this);
}
NodeDecl&& NodeDecl::optional_input(std::string name, std::string port_type, std::string doc_text,
                                    InputPolicy policy) && {
  InputDecl d = make_input(std::move(name), std::move(port_type), std::move(doc_text), policy);
  d.optional = true;
  inputs.push_back(std::move(d));
  return std::move(*this);
}
NodeDecl&& NodeDecl::latest_input(std::string name, std::string port_type, std::string doc_text,
                                  double max_age_s) && {
  InputDecl d =
      make_input(std::move(name), std::move(port_type), std::move(doc_text), InputPolicy::Latest);
  d.max_age_s = max_age_s;
  inputs.push_back(std::move(d));
  return std::move(*this);
}
NodeDecl&& NodeDecl::bounded_input(std::string name, std::string port_type, std::string doc_text,
                                   std::size_t capacity, FullPolicy when_full) && {
  InputDecl d =
      make_input(std::move(name), std::move(port_type), std::move(doc_text), InputPolicy::Queue);
  d.capacity = capacity;
  d.when_full = when_full;
  inputs.push_back(std::move(d));
  return std::move(*this);
}
NodeDecl&& NodeDecl::collect_input(std::string name, std::string port_type,
                                   std::string doc_text) && {
  InputDecl d =
      make_input(std::move(name), std::move(port_type), std::move(doc_text), InputPolicy::Queue);
  d.collect_set = true;
  inputs.push_back(std::move(d));
  return std::move(*this);
}
NodeDecl&& NodeDecl::input(InputDecl d) && {
  inputs.push_back(std::move(d));
  return std::move(*this);
}
NodeDecl&& NodeDecl::output(std::string name, std::string port_type, std::string doc_text) && {
  outputs.push_back(OutputDecl{std::move(name), std::move(port_type), std::move(doc_text)});
  return std::move(*this);
}
NodeDecl&& NodeDecl::param(ParamDecl p) && {
  params.push_back(std::move(p));
  return std::move(*this);
}
NodeDecl&& NodeDecl::parallel() && {
  concurrency = Concurrency::Parallel;
  return std::move(*this);
}
NodeDecl&& NodeDecl::source() && {
  is_source = true;
  return std::move(*this);
}
NodeDecl&& NodeDecl::with_version(int v) && {
  version = v;
  return std::move(*this);
}

// --- Params ------------------------------------------------------------------------------------

Params::Params(const NodeDecl& decl, const json& values, std::filesystem::path base_dir)
    : base_dir_(std::move(base_dir)) {
  for (const auto& p : decl.params) {
    auto it = values.is_object() ? values.find(p.name) : values.end();
    if (it != values.end()) {
      values_[p.name] = *it;
      explicit_[p.name] = true;
    } else {
      values_[p.name] = p.default_value;
    }
  }
}

const json& Params::raw(std::string_view name) const {
  auto it = values_.find(name);
  if (it == values_.end())
    throw std::logic_error("node asked for undeclared param '" + std::string(name) + "'");
  return *it;
}
bool Params::get_bool(std::string_view name) const {
  return raw(name).get<bool>();
}
std::int64_t Params::get_int(std::string_view name) const {
  const json& v = raw(name);
  return v.is_number_float() ? static_cast<std::int64_t>(v.get<double>()) : v.get<std::int64_t>();
}
double Params::get_float(std::string_view name) const {
  return raw(name).get<double>();
}
std::string Params::get_string(std::string_view name) const {
  return raw(name).get<std::string>();
}
std::filesystem::path Params::get_path(std::string_view name) const {
  std::filesystem::path p = raw(name).get<std::string>();
  if (p.empty() || p.is_absolute()) return p;
  if (const auto it = path_base_.find(name); it != path_base_.end() && !it->second.empty())
    return (it->second / p).lexically_normal();
  if (base_dir_.empty()) return p;
  return (base_dir_ / p).lexically_normal();
}
void Params::set_path_base(const std::string& name, std::filesystem::path dir) {
  path_base_[name] = std::move(dir);
}
std::string Params::get_enum(std::string_view name) const {
  return raw(name).get<std::string>();
}
Vec3 Params::get_vec3(std::string_view name) const {
  const json& v = raw(name);
  return Vec3{v.at(0).get<double>(), v.at(1).get<double>(), v.at(2).get<double>()};
}
bool Params::is_set(std::string_view name) const {
  return explicit_.contains(name);
}

// --- Context helpers ---------------------------------------------------------------------------

namespace {
std::string names_of_inputs(const NodeDecl& d) {
  std::string r;
  for (auto& i : d.inputs) r += (r.empty() ? "" : ", ") + i.name;
  return r.empty() ? "(none)" : r;
}
std::string names_of_outputs(const NodeDecl& d) {
  std::string r;
  for (auto& o : d.outputs) r += (r.empty() ? "" : ", ") + o.name;
  return r.empty() ? "(none)" : r;
}
std::size_t checked_input(const Context& c, std::string_view name) {
  const int i = c.decl().input_index(name);
  if (i < 0)
    throw std::logic_error("node '" + c.node_id() + "' (" + c.decl().type + ") has no input '" +
                           std::string(name) + "'; inputs are: " + names_of_inputs(c.decl()));
  return static_cast<std::size_t>(i);
}
std::size_t checked_output(const Context& c, std::string_view name) {
  const int i = c.decl().output_index(name);
  if (i < 0)
    throw std::logic_error("node '" + c.node_id() + "' (" + c.decl().type + ") has no output '" +
                           std::string(name) + "'; outputs are: " + names_of_outputs(c.decl()));
  return static_cast<std::size_t>(i);
}
}  // namespace

const Message& Context::input(std::string_view name) const {
  return input(checked_input(*this, name));
}
std::span<const Message> Context::input_set(std::string_view name) const {
  return input_set(checked_input(*this, name));
}
bool Context::is_stale(std::string_view name) const {
  return is_stale(checked_input(*this, name));
}
bool Context::is_connected(std::string_view name) const {
  return is_connected(checked_input(*this, name));
}
void Context::emit(std::string_view output, Message m) {
  emit(checked_output(*this, output), std::move(m));
}
void Context::emit(std::string_view output, Message m, const EmitMeta& meta) {
  emit(checked_output(*this, output), std::move(m), meta);
}

// --- Registry ----------------------------------------------------------------------------------

struct NodeRegistry::Impl {
  mutable std::mutex mutex;
  std::map<std::string, std::unique_ptr<NodeDecl>, std::less<>> decls;
};

NodeRegistry::NodeRegistry() : impl_(new Impl) {}

NodeRegistry& NodeRegistry::instance() {
  static NodeRegistry registry;
  return registry;
}

void NodeRegistry::add(NodeDecl decl) {
  std::lock_guard lock(impl_->mutex);
  if (decl.type.find('.') == std::string::npos)
    throw std::logic_error("node type id '" + decl.type + "' must be 'category.Name'");
  if (impl_->decls.count(decl.type))
    throw std::logic_error("node type '" + decl.type + "' registered twice");
  // Every node type has `on_error` (what the executor does when process() throws).
  if (decl.find_param(kOnErrorParam) == nullptr)
    decl.params.push_back(ParamDecl::choice(
        std::string(kOnErrorParam), "stop", {"stop", "skip"},
        "what the run does when this node throws on a message: stop = the run stops cleanly with "
        "the error on this node; skip = the message is dropped, the error is counted and shown "
        "on the node (state warning), and the run goes on"));
  auto key = decl.type;
  impl_->decls.emplace(std::move(key), std::make_unique<NodeDecl>(std::move(decl)));
}

const NodeDecl* NodeRegistry::find(std::string_view type) const {
  std::lock_guard lock(impl_->mutex);
  auto it = impl_->decls.find(type);
  return it == impl_->decls.end() ? nullptr : it->second.get();
}

std::vector<const NodeDecl*> NodeRegistry::all() const {
  std::lock_guard lock(impl_->mutex);
  std::vector<const NodeDecl*> r;
  for (auto& [k, d] : impl_->decls) r.push_back(d.get());
  return r;
}

namespace {
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) ==
                        std::tolower(static_cast<unsigned char>(b[j - 1]));
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (same ? 0 : 1)});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}
}  // namespace

std::vector<std::string> NodeRegistry::closest(std::string_view type, std::size_t n) const {
  std::vector<std::pair<std::size_t, std::string>> scored;
  for (const auto* d : all()) {
    // Compare with the whole id and with the part after the category, so "Threshhold" finds
    // "segmentation.Threshold".
    std::size_t s = edit_distance(type, d->type);
    const auto dot = d->type.find('.');
    if (dot != std::string::npos) s = std::min(s, edit_distance(type, d->type.substr(dot + 1)));
    scored.emplace_back(s, d->type);
  }
  std::sort(scored.begin(), scored.end());
  std::vector<std::string> r;
  for (std::size_t i = 0; i < scored.size() && i < n; ++i) r.push_back(scored[i].second);
  return r;
}

}  // namespace cathflow
