// tests/nodes/devices/harness.hpp — runs one node outside the executor: a Context that records
// what the node emits, and helpers to build the node from the registry with params. Lets the
// tests drive sources and processing nodes step by step, in a chosen order.
#pragma once

#include <catch2/catch.hpp>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/graph/node.hpp"

namespace cathflow::test {

struct Emitted {
  std::string output;
  Message message;
};

class HarnessContext final : public Context {
 public:
  HarnessContext(const NodeDecl& decl, Params params) : decl_(decl), params_(std::move(params)) {
    inputs_.resize(decl.inputs.size());
    stale_.assign(decl.inputs.size(), false);
  }
  const std::string& node_id() const override { return id_; }
  const Params& params() const override { return params_; }
  const std::filesystem::path& out_dir() const override { return out_dir_; }
  const Message& input(std::size_t i) const override { return inputs_.at(i); }
  std::span<const Message> input_set(std::size_t) const override { return {}; }
  bool is_stale(std::size_t i) const override { return stale_.at(i); }
  void emit(std::size_t output, Message m) override {
    const Message& t = trigger();
    m.timestamp_ns = t.timestamp_ns;
    m.seq = t.seq;
    m.set = t.set;
    emitted.push_back({decl_.outputs.at(output).name, std::move(m)});
  }
  void emit(std::size_t output, Message m, const EmitMeta& meta) override {
    m.timestamp_ns = meta.timestamp_ns;
    m.seq = meta.seq;
    m.set = meta.set;
    emitted.push_back({decl_.outputs.at(output).name, std::move(m)});
  }
  const Message& trigger() const override {
    for (std::size_t i = 0; i < decl_.inputs.size(); ++i)
      if (decl_.inputs[i].policy == InputPolicy::Queue) return inputs_[i];
    static const Message none;
    return none;
  }
  void warn(std::string m) override { warnings.push_back(std::move(m)); }
  void info(std::string) override {}
  void progress(double) override {}
  bool stop_requested() const override { return false; }
  std::int64_t now_ns() const override { return 0; }
  const NodeDecl& decl() const override { return decl_; }

  /// Sets an input for the next firing.
  void set_input(std::string_view name, Message m) {
    const int i = decl_.input_index(name);
    REQUIRE(i >= 0);
    inputs_[static_cast<std::size_t>(i)] = std::move(m);
  }
  void set_stale(std::string_view name, bool s) { stale_[decl_.input_index(name)] = s; }
  std::vector<Message> take(std::string_view output) {
    std::vector<Message> out, rest;
    for (auto& e : emitted) (e.output == output ? out : rest).push_back(e.message);
    std::vector<Emitted> keep;
    for (auto& e : emitted)
      if (e.output != output) keep.push_back(e);
    emitted = std::move(keep);
    return out;
  }

  std::vector<Emitted> emitted;
  std::vector<std::string> warnings;
  std::filesystem::path out_dir_;

 private:
  const NodeDecl& decl_;
  Params params_;
  std::string id_ = "node";
  std::vector<Message> inputs_;
  std::vector<bool> stale_;
};

struct NodeUnderTest {
  const NodeDecl* decl = nullptr;
  std::unique_ptr<Node> node;
  std::unique_ptr<HarnessContext> ctx;
};

/// Builds and configures a registered node with the given params (validated defaults filled).
inline NodeUnderTest make_node(const std::string& type, const json& params = json::object()) {
  NodeUnderTest t;
  t.decl = NodeRegistry::instance().find(type);
  REQUIRE(t.decl != nullptr);
  Params p(*t.decl, params, std::filesystem::current_path());
  t.node = t.decl->factory();
  t.node->configure(p);
  t.ctx = std::make_unique<HarnessContext>(*t.decl, p);
  return t;
}

template <class T>
Message message_of(std::shared_ptr<const T> v, std::int64_t t_ns, std::uint64_t seq = 0,
                   SetInfo set = {}) {
  Message m = make_message<T>(std::move(v));
  m.timestamp_ns = t_ns;
  m.seq = seq;
  m.set = set;
  return m;
}

}  // namespace cathflow::test
