// tests/support/node_harness.hpp — runs one node outside the executor.
//
// make_node(type, params) builds a registered node, fills its params with defaults as the
// executor does and configures it; its HarnessContext feeds chosen inputs (single messages,
// whole sets for collect inputs, staleness for latest inputs) and records what the node emits,
// its warnings and infos. Tests drive sources and processing nodes step by step, in a chosen
// order, and read the outputs with out<T>() or take().
#pragma once

#include <catch2/catch.hpp>
#include <filesystem>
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
    sets_.resize(decl.inputs.size());
    stale_.assign(decl.inputs.size(), false);
  }
  const std::string& node_id() const override { return id_; }
  const Params& params() const override { return params_; }
  const std::filesystem::path& out_dir() const override { return out_dir_; }
  const Message& input(std::size_t i) const override { return inputs_.at(i); }
  std::span<const Message> input_set(std::size_t i) const override { return sets_.at(i); }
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
  /// The first queue input that holds a message (as the executor's trigger).
  const Message& trigger() const override {
    for (std::size_t i = 0; i < decl_.inputs.size(); ++i)
      if (decl_.inputs[i].policy == InputPolicy::Queue && !inputs_[i].empty()) return inputs_[i];
    static const Message none;
    return none;
  }
  void warn(std::string m) override { warnings.push_back(std::move(m)); }
  void info(std::string m) override { infos.push_back(std::move(m)); }
  void progress(double) override {}
  bool stop_requested() const override { return false; }
  std::int64_t now_ns() const override { return 0; }
  const NodeDecl& decl() const override { return decl_; }

  /// Sets an input for the next firing.
  void set_input(std::string_view name, Message m) { inputs_[index(name)] = std::move(m); }
  template <class T>
  void set(std::string_view name, std::shared_ptr<const T> v, std::uint64_t seq = 0) {
    Message m = make_message<T>(std::move(v));
    m.seq = seq;
    set_input(name, std::move(m));
  }
  /// The whole set a collect input receives.
  void set_collection(std::string_view name, std::vector<Message> ms) {
    sets_[index(name)] = std::move(ms);
  }
  void clear(std::string_view name) { inputs_[index(name)] = Message{}; }
  void set_stale(std::string_view name, bool s) { stale_[index(name)] = s; }

  /// The payloads emitted on `output` so far, in order.
  template <class T>
  std::vector<std::shared_ptr<const T>> out(std::string_view output) const {
    std::vector<std::shared_ptr<const T>> r;
    for (const auto& e : emitted)
      if (e.output == output) r.push_back(e.message.template as<T>());
    return r;
  }
  /// Removes and returns the messages emitted on `output` so far.
  std::vector<Message> take(std::string_view output) {
    std::vector<Message> out;
    std::vector<Emitted> keep;
    for (auto& e : emitted) {
      if (e.output == output)
        out.push_back(std::move(e.message));
      else
        keep.push_back(std::move(e));
    }
    emitted = std::move(keep);
    return out;
  }

  std::vector<Emitted> emitted;
  std::vector<std::string> warnings, infos;
  std::filesystem::path out_dir_;

 private:
  std::size_t index(std::string_view name) const {
    const int i = decl_.input_index(name);
    REQUIRE(i >= 0);
    return static_cast<std::size_t>(i);
  }
  const NodeDecl& decl_;
  Params params_;
  std::string id_ = "under_test";
  std::vector<Message> inputs_;
  std::vector<std::vector<Message>> sets_;
  std::vector<bool> stale_;
};

struct NodeUnderTest {
  const NodeDecl* decl = nullptr;
  std::unique_ptr<Node> node;
  std::unique_ptr<HarnessContext> ctx;
  void fire() { node->process(*ctx); }
};

/// Builds and configures a registered node with the given params (defaults filled in).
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
