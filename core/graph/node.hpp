// cathflow/core/graph/node.hpp — how a node type is declared, implemented and registered.
//
// A node type is one .cpp file:
//
//   class Scale final : public cathflow::Node {
//    public:
//     static cathflow::NodeDecl declare() {
//       return cathflow::NodeDecl("core.Scale", "Multiplies each integer by a factor.")
//           .input("in", "Int", "numbers to scale")
//           .output("out", "Int", "scaled numbers")
//           .param(cathflow::ParamDecl::integer("factor", 2, "multiplier").range(-1000, 1000));
//     }
//     void configure(const cathflow::Params& p) override { factor_ = p.get_int("factor"); }
//     void process(cathflow::Context& ctx) override {
//       ctx.emit("out", std::make_shared<const std::int64_t>(*ctx.in<std::int64_t>("in") *
//       factor_));
//     }
//    private:
//     std::int64_t factor_ = 2;
//   };
//   CATHFLOW_REGISTER_NODE(Scale);
//
// The declaration is data: the CLI (`list-nodes`), the editor's palette and inspector, validation
// and the generated docs all read it. `process()` does the work and never parses JSON.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/graph/message.hpp"
#include "core/math/linalg.hpp"

namespace cathflow {

using json = nlohmann::ordered_json;

// ---------------------------------------------------------------------------------------------
// Declarations

enum class InputPolicy {
  Queue,   // every message, in order; multi-input nodes match queue inputs by sequence number
  Latest,  // sample-and-hold: the node reads the newest value and does not wait for a new one
};
enum class FullPolicy { Block, DropOldest };
enum class Concurrency { Serial, Parallel };

std::string_view to_string(InputPolicy p);
std::optional<InputPolicy> input_policy_from_string(std::string_view s);

struct InputDecl {
  std::string name;
  std::string type;  // port type name
  std::string doc;
  InputPolicy policy = InputPolicy::Queue;
  bool optional = false;     // may stay unconnected
  bool collect_set = false;  // gather a whole set (SetInfo) and fire once with all its messages
  std::size_t capacity = 0;  // queue bound, 0 = unbounded
  FullPolicy when_full = FullPolicy::Block;
  double max_age_s = 0;  // latest inputs: older than this counts as stale (0 = never stale)
};

struct OutputDecl {
  std::string name;
  std::string type;
  std::string doc;
};

enum class ParamType { Bool, Int, Float, String, Path, Enum, Vec3 };
std::string_view to_string(ParamType t);

struct ParamDecl {
  std::string name;
  ParamType type = ParamType::Float;
  json default_value;
  std::optional<double> min, max;
  std::string unit;
  std::vector<std::string> choices;  // Enum only
  std::string doc;

  static ParamDecl boolean(std::string name, bool def, std::string doc);
  static ParamDecl integer(std::string name, std::int64_t def, std::string doc);
  static ParamDecl real(std::string name, double def, std::string doc);
  static ParamDecl string(std::string name, std::string def, std::string doc);
  static ParamDecl path(std::string name, std::string def, std::string doc);
  static ParamDecl choice(std::string name, std::string def, std::vector<std::string> choices,
                          std::string doc);
  static ParamDecl vec3(std::string name, Vec3 def, std::string doc);

  ParamDecl&& range(std::optional<double> lo, std::optional<double> hi) &&;
  ParamDecl&& with_unit(std::string u) &&;
};

class Node;

/// The param every node type has (added at registration): "stop" or "skip".
inline constexpr std::string_view kOnErrorParam = "on_error";

struct NodeDecl {
  std::string type;  // stable id "category.Name"
  int version = 1;
  std::string doc;
  std::vector<InputDecl> inputs;
  std::vector<OutputDecl> outputs;
  std::vector<ParamDecl> params;
  Concurrency concurrency = Concurrency::Serial;
  bool is_source = false;  // produces on its own: Node::generate() is called until it returns false
  std::function<std::unique_ptr<Node>()> factory;

  NodeDecl() = default;
  NodeDecl(std::string type_id, std::string doc_text);

  std::string category() const;  // the part before the first '.'
  const InputDecl* find_input(std::string_view name) const;
  const OutputDecl* find_output(std::string_view name) const;
  const ParamDecl* find_param(std::string_view name) const;
  int input_index(std::string_view name) const;   // -1 when absent
  int output_index(std::string_view name) const;  // -1 when absent

  // Fluent builders, so a declaration reads as one expression.
  NodeDecl&& input(std::string name, std::string port_type, std::string doc_text,
                   InputPolicy policy = InputPolicy::Queue) &&;
  NodeDecl&& optional_input(std::string name, std::string port_type, std::string doc_text,
                            InputPolicy policy = InputPolicy::Latest) &&;
  NodeDecl&& collect_input(std::string name, std::string port_type, std::string doc_text) &&;
  NodeDecl&& input(InputDecl d) &&;
  /// A sample-and-hold input (required): the node reads the newest value; with max_age_s > 0 a
  /// value older than that is stale (Context::is_stale) — how device loss reaches a node.
  NodeDecl&& latest_input(std::string name, std::string port_type, std::string doc_text,
                          double max_age_s = 0) &&;
  /// A bounded queue input: at most `capacity` messages wait; when full the producer blocks or
  /// the oldest waiting message is dropped (counted in the run report).
  NodeDecl&& bounded_input(std::string name, std::string port_type, std::string doc_text,
                           std::size_t capacity, FullPolicy when_full = FullPolicy::DropOldest) &&;
  NodeDecl&& output(std::string name, std::string port_type, std::string doc_text) &&;
  NodeDecl&& param(ParamDecl p) &&;
  NodeDecl&& parallel() &&;
  NodeDecl&& source() &&;
  NodeDecl&& with_version(int v) &&;
};

// ---------------------------------------------------------------------------------------------
// Parameters as a node sees them: validated, defaults filled in, paths resolved.

class Params {
 public:
  Params() = default;
  /// `values` must have passed validation against `decl`; missing params take their default.
  Params(const NodeDecl& decl, const json& values, std::filesystem::path base_dir);

  bool get_bool(std::string_view name) const;
  std::int64_t get_int(std::string_view name) const;
  double get_float(std::string_view name) const;
  std::string get_string(std::string_view name) const;
  /// A path param, resolved against the graph file's folder when relative (or against the folder
  /// set_path_base() gave for it: `--set` values resolve against the current directory). Empty
  /// stays empty.
  std::filesystem::path get_path(std::string_view name) const;
  /// Relative values of path param `name` resolve against `dir` instead of base_dir().
  void set_path_base(const std::string& name, std::filesystem::path dir);
  std::string get_enum(std::string_view name) const;
  Vec3 get_vec3(std::string_view name) const;
  /// True when the graph gave the param explicitly (not its default).
  bool is_set(std::string_view name) const;
  const json& raw(std::string_view name) const;
  const json& values() const { return values_; }
  const std::filesystem::path& base_dir() const { return base_dir_; }

 private:
  json values_ = json::object();
  json explicit_ = json::object();
  std::filesystem::path base_dir_;
  std::map<std::string, std::filesystem::path, std::less<>> path_base_;
};

// ---------------------------------------------------------------------------------------------
// The node's view of the run.

/// Timestamp, sequence and set a source gives a message it makes.
struct EmitMeta {
  std::int64_t timestamp_ns = 0;
  std::uint64_t seq = 0;
  SetInfo set;
};

class Context {
 public:
  virtual ~Context() = default;

  virtual const std::string& node_id() const = 0;
  virtual const Params& params() const = 0;
  /// The run's output folder (`--out`), empty when none was given.
  virtual const std::filesystem::path& out_dir() const = 0;

  // Inputs of the current firing. Optional inputs never connected, or latest inputs that have
  // not had a value yet, are empty messages.
  virtual const Message& input(std::size_t index) const = 0;
  const Message& input(std::string_view name) const;
  bool has_input(std::string_view name) const { return !input(name).empty(); }
  template <class T>
  std::shared_ptr<const T> in(std::string_view name) const {
    return input(name).as<T>();
  }
  /// For collect_set inputs: the whole set, ordered by SetInfo::index.
  virtual std::span<const Message> input_set(std::size_t index) const = 0;
  std::span<const Message> input_set(std::string_view name) const;
  /// For latest inputs with a max age: whether the held value is older than that.
  virtual bool is_stale(std::size_t index) const = 0;
  bool is_stale(std::string_view name) const;

  // Outputs. Without meta, the message keeps the triggering input's timestamp, sequence and set
  // (for sources: the run clock's time and the node's own running sequence).
  virtual void emit(std::size_t output, Message m) = 0;
  virtual void emit(std::size_t output, Message m, const EmitMeta& meta) = 0;
  void emit(std::string_view output, Message m);
  void emit(std::string_view output, Message m, const EmitMeta& meta);
  template <class T>
  void emit(std::string_view output, std::shared_ptr<const T> value) {
    emit(output, make_message<T>(std::move(value)));
  }
  template <class T>
  void emit(std::string_view output, std::shared_ptr<const T> value, const EmitMeta& meta) {
    emit(output, make_message<T>(std::move(value)), meta);
  }

  /// The trigger's metadata (the first queue input's), for nodes that build EmitMeta themselves.
  virtual const Message& trigger() const = 0;

  // Diagnostics shown on the node (not the log).
  virtual void warn(std::string message) = 0;
  virtual void info(std::string message) = 0;
  /// Progress of a long batch step, 0..1 (shown by the CLI and the editor).
  virtual void progress(double fraction) = 0;
  /// True once the run is stopping (cancelled, failed, or stop requested): return promptly.
  virtual bool stop_requested() const = 0;
  /// The run clock, in nanoseconds (simulated time in simulated live runs).
  virtual std::int64_t now_ns() const = 0;
  /// Waits on the run clock (a device source polling for data uses this, never an unbounded
  /// blocking call). Returns false as soon as the run is stopping. In simulated runs it returns
  /// at once: time advances by the timestamps of what sources emit.
  virtual bool wait_for_ns(std::int64_t ns) { return !stop_requested(); }
  /// True in live runs (`cathflow run --live`).
  virtual bool is_live() const { return false; }
  /// Whether input `index` has a link in the graph (optional inputs may have none).
  virtual bool is_connected(std::size_t index) const { return index < decl().inputs.size(); }
  bool is_connected(std::string_view name) const;
  /// The run so far as JSON, in the shape of the `--report` file's "nodes" object
  /// ({id: {type, state, calls, time_ms_total, ...}}) plus "wall_ms": for report nodes, which
  /// call it from finish() (by then every node upstream has finished). Empty outside a run.
  virtual json run_summary() const { return json::object(); }

  virtual const NodeDecl& decl() const = 0;
};

class Node {
 public:
  virtual ~Node() = default;
  /// Called once before the run with validated parameters. Throw std::exception to fail the node.
  virtual void configure(const Params&) {}
  /// Processing nodes: one firing (every queue input has a message, every latest one has had one).
  virtual void process(Context&) {}
  /// Sources: emit zero or more messages; return false at end of stream.
  virtual bool generate(Context&) { return false; }
  /// Called once after all work has drained (or the run stopped): flush and close files here.
  virtual void finish(Context&) {}
  /// Sources: called from another thread when the run stops, to unblock a generate() that waits
  /// on a device (close the descriptor, notify the condition variable ...). Must be thread-safe.
  virtual void interrupt() {}
};

// ---------------------------------------------------------------------------------------------
// Registry

class NodeRegistry {
 public:
  static NodeRegistry& instance();
  /// Registers a type. A duplicate id throws std::logic_error (a programming error).
  void add(NodeDecl decl);
  const NodeDecl* find(std::string_view type) const;
  /// All types, sorted by id.
  std::vector<const NodeDecl*> all() const;
  /// The registered ids closest to `type` (edit distance), best first.
  std::vector<std::string> closest(std::string_view type, std::size_t n = 3) const;

 private:
  NodeRegistry();
  struct Impl;
  Impl* impl_;
};

namespace detail {
template <class T>
struct NodeRegistrar {
  NodeRegistrar() {
    NodeDecl d = T::declare();
    d.factory = [] { return std::unique_ptr<Node>(new T()); };
    NodeRegistry::instance().add(std::move(d));
  }
};
}  // namespace detail

}  // namespace cathflow

#define CATHFLOW_REGISTER_NODE(Class)                                                      \
  static const ::cathflow::detail::NodeRegistrar<Class> CATHFLOW_PT_CONCAT(cathflow_node_, \
                                                                           __COUNTER__) {}
