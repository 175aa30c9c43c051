// tests/nodes/meshing/node_harness.hpp — runs one node outside the executor for the meshing and
// segmentation tests: a Context that feeds chosen inputs (including whole sets for collect
// inputs), records emitted messages, info and warnings, and builds the node from the registry.
#pragma once

#include <catch2/catch.hpp>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/graph/node.hpp"

namespace cathflow::test {

class MeshingContext final : public Context {
 public:
  MeshingContext(const NodeDecl& decl, Params params) : decl_(decl), params_(std::move(params)) {
    inputs_.resize(decl.inputs.size());
    sets_.resize(decl.inputs.size());
  }
  const std::string& node_id() const override { return id_; }
  const Params& params() const override { return params_; }
  const std::filesystem::path& out_dir() const override { return out_dir_; }
  const Message& input(std::size_t i) const override { return inputs_.at(i); }
  std::span<const Message> input_set(std::size_t i) const override { return sets_.at(i); }
  bool is_stale(std::size_t) const override { return false; }
  void emit(std::size_t output, Message m) override {
    const Message& t = trigger();
    m.timestamp_ns = t.timestamp_ns;
    m.seq = t.seq;
    m.set = t.set;
    emitted_.push_back({decl_.outputs.at(output).name, std::move(m)});
  }
  void emit(std::size_t output, Message m, const EmitMeta& meta) override {
    m.timestamp_ns = meta.timestamp_ns;
    m.seq = meta.seq;
    m.set = meta.set;
    emitted_.push_back({decl_.outputs.at(output).name, std::move(m)});
  }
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

  template <class T>
  void set(std::string_view name, std::shared_ptr<const T> v, std::uint64_t seq = 0) {
    const int i = decl_.input_index(name);
    REQUIRE(i >= 0);
    Message m = make_message<T>(std::move(v));
    m.seq = seq;
    inputs_[static_cast<std::size_t>(i)] = std::move(m);
  }
  void set_collection(std::string_view name, std::vector<Message> ms) {
    const int i = decl_.input_index(name);
    REQUIRE(i >= 0);
    sets_[static_cast<std::size_t>(i)] = std::move(ms);
  }
  void clear(std::string_view name) { inputs_[decl_.input_index(name)] = Message{}; }
  /// The payloads emitted on `output`, in order.
  template <class T>
  std::vector<std::shared_ptr<const T>> out(std::string_view output) const {
    std::vector<std::shared_ptr<const T>> r;
    for (const auto& e : emitted_)
      if (e.first == output) r.push_back(e.second.template as<T>());
    return r;
  }

  std::vector<std::string> warnings, infos;
  std::filesystem::path out_dir_;

 private:
  const NodeDecl& decl_;
  Params params_;
  std::string id_ = "under_test";
  std::vector<Message> inputs_;
  std::vector<std::vector<Message>> sets_;
  std::vector<std::pair<std::string, Message>> emitted_;
};

struct NodeRig {
  const NodeDecl* decl = nullptr;
  std::unique_ptr<Node> node;
  std::unique_ptr<MeshingContext> ctx;
  void fire() { node->process(*ctx); }
};

/// Builds and configures a registered node; params are filled with defaults as the executor does.
inline NodeRig make_rig(const std::string& type, const json& params = json::object()) {
  NodeRig r;
  r.decl = NodeRegistry::instance().find(type);
  REQUIRE(r.decl != nullptr);
  Params p(*r.decl, params, std::filesystem::current_path());
  r.node = r.decl->factory();
  r.node->configure(p);
  r.ctx = std::make_unique<MeshingContext>(*r.decl, p);
  return r;
}

}  // namespace cathflow::test
