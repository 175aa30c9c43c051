// Small general-purpose nodes (see basic_nodes.hpp).
#include "core/nodes/basic_nodes.hpp"

#include <chrono>
#include <sstream>
#include <thread>

#include "core/graph/graph_io.hpp"

namespace cathflow {

namespace {

class Counter final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("core.Counter",
                    "Emits `count` integers start, start+step, ... as one finite set (each "
                    "message carries its index and the set size), then ends its stream.")
        .source()
        .output("out", "Int", "the integers, sequence numbers 0 .. count-1")
        .param(ParamDecl::integer("count", 10, "how many integers to emit").range(0, 1e12))
        .param(ParamDecl::integer("start", 0, "first value"))
        .param(ParamDecl::integer("step", 1, "increment between values"))
        .param(ParamDecl::integer("batch", 1024,
                                  "integers emitted per generate() call (how often the source "
                                  "checks for a stop)")
                   .range(1, 1e9));
  }
  void configure(const Params& p) override {
    count_ = static_cast<std::uint64_t>(p.get_int("count"));
    value_ = p.get_int("start");
    step_ = p.get_int("step");
    batch_ = static_cast<std::uint64_t>(p.get_int("batch"));
  }
  bool generate(Context& ctx) override {
    const std::uint64_t end = std::min(count_, next_ + batch_);
    for (; next_ < end; ++next_) {
      EmitMeta meta;
      meta.seq = next_;
      meta.timestamp_ns = ctx.now_ns();
      meta.set = SetInfo{1, static_cast<std::int32_t>(next_), static_cast<std::int32_t>(count_)};
      if (count_ > static_cast<std::uint64_t>(INT32_MAX)) meta.set = SetInfo{};
      ctx.emit("out", std::make_shared<const std::int64_t>(value_), meta);
      value_ += step_;
    }
    return next_ < count_;
  }

 private:
  std::uint64_t count_ = 0, next_ = 0, batch_ = 1024;
  std::int64_t value_ = 0, step_ = 1;
};
CATHFLOW_REGISTER_NODE(Counter);

class Constant final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("core.Constant", "Emits one number, once, then ends its stream.")
        .source()
        .output("out", "Float", "the value")
        .param(ParamDecl::real("value", 0.0, "the number to emit"));
  }
  void configure(const Params& p) override { value_ = p.get_float("value"); }
  bool generate(Context& ctx) override {
    ctx.emit("out", std::make_shared<const double>(value_));
    return false;
  }

 private:
  double value_ = 0;
};
CATHFLOW_REGISTER_NODE(Constant);

class PassThrough final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("core.PassThrough",
                    "Forwards every message unchanged (same payload, no copy). Handy to tap or "
                    "rename a connection.")
        .parallel()
        .input("in", "Any", "messages of any type")
        .output("out", "Any", "the same messages");
  }
  void process(Context& ctx) override { ctx.emit(0, ctx.input(0)); }
};
CATHFLOW_REGISTER_NODE(PassThrough);

class Scale final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("core.Scale", "Multiplies each integer by a factor.")
        .parallel()
        .input("in", "Int", "integers")
        .output("out", "Int", "in x factor")
        .param(ParamDecl::integer("factor", 2, "multiplier"));
  }
  void configure(const Params& p) override { factor_ = p.get_int("factor"); }
  void process(Context& ctx) override {
    ctx.emit("out", std::make_shared<const std::int64_t>(*ctx.in<std::int64_t>("in") * factor_));
  }

 private:
  std::int64_t factor_ = 2;
};
CATHFLOW_REGISTER_NODE(Scale);

class Add final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("core.Add",
                    "Adds two integers that belong together: messages on `a` and `b` are matched "
                    "by sequence number (the same source message reached both by two branches).")
        .parallel()
        .input("a", "Int", "first addend")
        .input("b", "Int", "second addend")
        .output("sum", "Int", "a + b");
  }
  void process(Context& ctx) override {
    ctx.emit("sum", std::make_shared<const std::int64_t>(*ctx.in<std::int64_t>("a") +
                                                         *ctx.in<std::int64_t>("b")));
  }
};
CATHFLOW_REGISTER_NODE(Add);

class Sleep final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("core.Sleep",
                    "Forwards each message after waiting (simulates a slow node; for tests and "
                    "demonstrations of parallel phases).")
        .parallel()
        .input("in", "Any", "messages")
        .output("out", "Any", "the same messages, later")
        .param(ParamDecl::real("ms", 10.0, "wait per message").range(0, 60000).with_unit("ms"));
  }
  void configure(const Params& p) override { ms_ = p.get_float("ms"); }
  void process(Context& ctx) override {
    const auto until =
        std::chrono::steady_clock::now() + std::chrono::duration<double, std::milli>(ms_);
    while (std::chrono::steady_clock::now() < until && !ctx.stop_requested())
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    ctx.emit(0, ctx.input(0));
  }

 private:
  double ms_ = 10;
};
CATHFLOW_REGISTER_NODE(Sleep);

}  // namespace

NodeDecl SinkNode::declare() {
  return NodeDecl("core.Sink",
                  "Records what it receives: sequence, timestamp, set index, type and (for Int, "
                  "Float, String) the value. With `write`, saves them to <out>/<node id>.jsonl "
                  "at the end of the run.")
      .input("in", "Any", "messages of any type")
      .param(ParamDecl::boolean("write", true,
                                "write the records to <out>/<id>.<format> when the run has --out"))
      .param(ParamDecl::choice("format", "jsonl", {"jsonl", "csv"},
                               "file format: JSON lines, or CSV with a header row"))
      .param(ParamDecl::integer("keep_payloads", 0,
                                "hold on to the first N payloads (so payload identities can be "
                                "compared in tests)")
                 .range(0, 1e9));
}

void SinkNode::configure(const Params& p) {
  write_ = p.get_bool("write");
  csv_ = p.get_enum("format") == "csv";
  keep_ = static_cast<std::size_t>(p.get_int("keep_payloads"));
}

void SinkNode::process(Context& ctx) {
  const Message& m = ctx.input(0);
  SinkRecord r;
  r.seq = m.seq;
  r.timestamp_ns = m.timestamp_ns;
  r.set_index = m.set.index;
  r.set_size = m.set.size;
  r.type = std::string(m.type_name());
  r.source = std::string(m.source);
  r.payload = m.payload.get();
  if (r.type == "Int") r.value = std::to_string(*m.as<std::int64_t>());
  if (r.type == "Float") {
    std::ostringstream o;
    o << *m.as<double>();
    r.value = o.str();
  }
  if (r.type == "String") r.value = *m.as<std::string>();
  std::lock_guard lock(mutex_);
  if (held_.size() < keep_) held_.push_back(m.payload);
  records_.push_back(std::move(r));
}

void SinkNode::finish(Context& ctx) {
  if (!write_ || ctx.out_dir().empty()) return;
  std::string text = csv_ ? "seq,timestamp_ns,set_index,set_size,type,source,value\n" : "";
  std::lock_guard lock(mutex_);
  // A run cancelled (a node failed, or a stop) before anything reached the sink leaves no file:
  // an empty record list would look like a result.
  if (records_.empty() && ctx.stop_requested()) return;
  for (const auto& r : records_) {
    if (csv_) {
      text += std::to_string(r.seq) + "," + std::to_string(r.timestamp_ns) + "," +
              std::to_string(r.set_index) + "," + std::to_string(r.set_size) + "," + r.type + "," +
              r.source + "," + json(r.value).dump() + "\n";
      continue;
    }
    json j{{"seq", r.seq},
           {"timestamp_ns", r.timestamp_ns},
           {"set_index", r.set_index},
           {"set_size", r.set_size},
           {"type", r.type},
           {"source", r.source},
           {"value", r.value}};
    text += j.dump() + "\n";
  }
  std::filesystem::create_directories(ctx.out_dir());
  write_file_atomic(ctx.out_dir() / (ctx.node_id() + (csv_ ? ".csv" : ".jsonl")), text);
}

std::vector<SinkRecord> SinkNode::records() const {
  std::lock_guard lock(mutex_);
  return records_;
}

CATHFLOW_REGISTER_NODE(SinkNode);

}  // namespace cathflow
