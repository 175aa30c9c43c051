// Node types used only by the core tests: a thrower, a set collector, a shuffled set source, a
// queue+latest join, and a node with enum and vec3 params.
#include <algorithm>
#include <random>
#include <stdexcept>
#include <thread>

#include "test_nodes.hpp"

namespace cathflow::test {

NodeDecl SetCollector::declare() {
  return NodeDecl("test.SetCollector", "Collects a set of Int; emits the sum.")
      .collect_input("in", "Int", "the set")
      .output("sum", "Int", "sum of the set");
}

void SetCollector::process(Context& ctx) {
  std::vector<std::int64_t> v;
  std::int64_t sum = 0;
  for (const Message& m : ctx.input_set("in")) {
    v.push_back(*m.as<std::int64_t>());
    sum += v.back();
  }
  {
    std::lock_guard l(m_);
    firings_.push_back(v);
  }
  ctx.emit("sum", std::make_shared<const std::int64_t>(sum));
}
CATHFLOW_REGISTER_NODE(SetCollector);

namespace {

class Thrower final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.Thrower", "Forwards Int; throws when it sees `at`.")
        .input("in", "Int", "numbers")
        .output("out", "Int", "numbers")
        .param(ParamDecl::integer("at", 5, "value that throws"))
        .parallel();
  }
  void configure(const Params& p) override { at_ = p.get_int("at"); }
  void process(Context& ctx) override {
    const auto v = *ctx.in<std::int64_t>("in");
    if (v == at_) throw std::runtime_error("boom at value " + std::to_string(v));
    ctx.emit("out", ctx.input(0));
  }

 private:
  std::int64_t at_ = 5;
};
CATHFLOW_REGISTER_NODE(Thrower);

class ShuffledSet final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.ShuffledSet", "Emits values 0..n-1 as one set, in shuffled order.")
        .source()
        .output("out", "Int", "values")
        .param(ParamDecl::integer("n", 20, "set size").range(1, 100000))
        .param(ParamDecl::integer("seed", 7, "shuffle seed"));
  }
  void configure(const Params& p) override {
    n_ = static_cast<int>(p.get_int("n"));
    seed_ = static_cast<unsigned>(p.get_int("seed"));
  }
  bool generate(Context& ctx) override {
    std::vector<int> order(n_);
    for (int i = 0; i < n_; ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), std::mt19937(seed_));
    for (int i : order) {
      EmitMeta meta{ctx.now_ns(), static_cast<std::uint64_t>(i), SetInfo{42, i, n_}};
      ctx.emit("out", std::make_shared<const std::int64_t>(i), meta);
    }
    return false;
  }

 private:
  int n_ = 20;
  unsigned seed_ = 7;
};
CATHFLOW_REGISTER_NODE(ShuffledSet);

class LatestJoin final : public Node {
 public:
  static NodeDecl declare() {
    InputDecl mesh;
    mesh.name = "held";
    mesh.type = "Int";
    mesh.doc = "sample-and-hold value";
    mesh.policy = InputPolicy::Latest;
    return NodeDecl("test.LatestJoin", "Emits frame * 1000 + the held value.")
        .input("frame", "Int", "per-frame values")
        .input(std::move(mesh))
        .output("out", "Int", "combined");
  }
  void process(Context& ctx) override {
    ctx.emit("out", std::make_shared<const std::int64_t>(*ctx.in<std::int64_t>("frame") * 1000 +
                                                         *ctx.in<std::int64_t>("held")));
  }
};
CATHFLOW_REGISTER_NODE(LatestJoin);

class Modes final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("test.Modes", "Has enum, vec3 and ranged float params; does nothing.")
        .source()
        .param(ParamDecl::choice("mode", "fixed", {"fixed", "otsu"}, "mode"))
        .param(ParamDecl::vec3("seed_point", {0, 0, 0}, "a point").with_unit("mm"))
        .param(ParamDecl::real("level", 0.5, "level").range(0, 1));
  }
};
CATHFLOW_REGISTER_NODE(Modes);

}  // namespace
}  // namespace cathflow::test
