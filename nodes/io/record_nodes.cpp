// io.Recorder and io.Replayer: record any stream of a graph to a session folder (nodes/io
// session.hpp) and play it back with its original timestamps, at a speed factor, with looping.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "core/graph/codec.hpp"
#include "core/graph/node.hpp"
#include "nodes/io/session.hpp"

namespace cathflow::io {
namespace {

namespace fs = std::filesystem;

class Recorder final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("io.Recorder",
                    "Records every message it receives (payload, timestamp, sequence, set) to one "
                    "stream of a session folder: an append-only file of length-prefixed, "
                    "CRC-checked records, plus the session.json index. Several recorders (one "
                    "stream each) may share a session. Killing the process loses at most the "
                    "record being written; reopening a stream reports how many records were "
                    "recovered. The payload's port type must have a codec (core/graph/codec.hpp).")
        .input("in", "Any", "messages to record (any port type with a codec)")
        .param(ParamDecl::path("session", "",
                               "session folder (relative to the graph file); empty = "
                               "<out>/session"))
        .param(ParamDecl::string("stream", "",
                                 "stream name (file <session>/<stream>.cfstream); empty = the "
                                 "node's id"))
        .param(ParamDecl::choice("mode", "new", {"new", "append", "overwrite"},
                                 "when the stream already has records: fail (new), add to them "
                                 "after recovering a torn tail (append), or replace them "
                                 "(overwrite)"))
        .param(ParamDecl::choice("flush", "write", {"write", "fsync", "buffered"},
                                 "write: each record handed to the OS at once (survives kill -9); "
                                 "fsync: each record also forced to disk (survives power loss, "
                                 "slow); buffered: 1 MiB buffer (fastest; a crash loses it)"))
        .param(ParamDecl::real("index_interval_s", 1.0,
                               "how often session.json is rewritten while recording (0 = only at "
                               "the end); it can always be rebuilt from the stream files")
                   .range(0, 3600)
                   .with_unit("s"))
        .param(ParamDecl::string("type", "",
                                 "expected port type (optional): checked for a codec when the "
                                 "graph is configured, and every message must have it; empty = "
                                 "any type with a codec, checked on the first message"));
  }

  void configure(const Params& p) override {
    session_ = p.get_path("session");
    stream_ = p.get_string("stream");
    const std::string mode = p.get_enum("mode");
    mode_ = mode == "append"      ? OpenMode::Append
            : mode == "overwrite" ? OpenMode::Overwrite
                                  : OpenMode::New;
    const std::string flush = p.get_enum("flush");
    flush_ = flush == "fsync"      ? FlushPolicy::Fsync
             : flush == "buffered" ? FlushPolicy::Buffered
                                   : FlushPolicy::Write;
    index_interval_ = std::chrono::duration<double>(p.get_float("index_interval_s"));
    type_ = p.get_string("type");
    if (!stream_.empty() && !valid_stream_name(stream_))
      throw std::runtime_error("param 'stream': '" + stream_ +
                               "' is not a valid stream name (expected letters, digits, '_', '-', "
                               "'.', not starting with '.')");
    if (!type_.empty()) CodecRegistry::instance().require(type_);  // throws naming the type
  }

  void process(Context& ctx) override {
    try {
      open(ctx);
    } catch (...) {
      open_failed_ = true;
      throw;
    }
    const Message& m = ctx.input(0);
    const std::string type(m.type_name());
    if (!type_.empty() && type != type_)
      throw std::runtime_error("stream '" + stream_ + "' expects " + type_ +
                               " messages (param "
                               "'type'), received " +
                               type + " from '" + std::string(m.source) + "'");
    StreamRecord r;
    r.timestamp_ns = m.timestamp_ns;
    r.seq = m.seq;
    r.set = m.set;
    r.type = type;
    r.payload = encode_payload(m, &r.codec_version);  // throws naming a type without a codec
    session_w_->append(stream_, r);
    ++written_;
    const auto now = std::chrono::steady_clock::now();
    if (index_interval_.count() > 0 && now - last_index_ >= index_interval_) {
      session_w_->write_index();
      last_index_ = now;
    }
  }

  void finish(Context& ctx) override {
    if (open_failed_) return;  // already reported by process()
    open(ctx);                 // a stream with no messages still appears in the session
    session_w_->close_stream(stream_);
    session_w_->write_index();
    ctx.info("recorded " + std::to_string(written_) + " records to " +
             stream_path(session_w_->folder(), stream_).string() +
             (recovery_.empty() ? "" : " (" + recovery_ + ")"));
    session_w_.reset();
  }

 private:
  void open(Context& ctx) {
    if (session_w_) return;
    if (stream_.empty()) stream_ = ctx.node_id();
    fs::path folder = session_;
    if (folder.empty()) {
      if (ctx.out_dir().empty())
        throw std::runtime_error(
            "param 'session' is empty and the run has no output folder "
            "(--out): give a session folder");
      folder = ctx.out_dir() / "session";
    }
    session_w_ = SessionWriter::open(folder);
    try {
      const StreamWriter& w = session_w_->open_stream(stream_, mode_, flush_);
      if (w.recovery().existed) {
        recovery_ = w.recovery().summary();
        ctx.info("stream '" + stream_ + "' reopened: " + recovery_);
      }
      session_w_->write_index();
    } catch (...) {
      session_w_.reset();
      throw;
    }
    last_index_ = std::chrono::steady_clock::now();
  }

  fs::path session_;
  std::string stream_, type_, recovery_;
  OpenMode mode_ = OpenMode::New;
  FlushPolicy flush_ = FlushPolicy::Write;
  std::chrono::duration<double> index_interval_{1.0};
  std::chrono::steady_clock::time_point last_index_;
  std::shared_ptr<SessionWriter> session_w_;
  std::uint64_t written_ = 0;
  bool open_failed_ = false;
};
CATHFLOW_REGISTER_NODE(Recorder);

class Replayer final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("io.Replayer",
                    "Plays one stream of a recorded session back: each message with its recorded "
                    "sequence, set and timestamp (rescaled about the first one by 1/speed), so a "
                    "live run's clock paces it (real time with --realtime, as fast as possible "
                    "with --simulated). With loop, plays again and again with timestamps, "
                    "sequence numbers and set ids continuing upwards. Damaged records are "
                    "skipped and counted.")
        .source()
        .output("out", "Any", "the recorded messages, with their recorded port type")
        .param(ParamDecl::path("session", "", "session folder (relative to the graph file)"))
        .param(ParamDecl::string("stream", "", "stream name (file <session>/<stream>.cfstream)"))
        .param(ParamDecl::real("speed", 1.0,
                               "speed factor: 1 = as recorded, 4 = four times faster (timestamps "
                               "divided by 4 about the first one)")
                   .range(0.001, 1e6))
        .param(ParamDecl::boolean("loop", false,
                                  "start again at the end (ends only when the run stops)"))
        .param(ParamDecl::integer("batch", 64,
                                  "records emitted per generate() call (how often the source "
                                  "checks for a stop)")
                   .range(1, 1e6));
  }

  void configure(const Params& p) override {
    const fs::path session = p.get_path("session");
    const std::string stream = p.get_string("stream");
    speed_ = p.get_float("speed");
    loop_ = p.get_bool("loop");
    batch_ = static_cast<std::uint64_t>(p.get_int("batch"));
    if (session.empty()) throw std::runtime_error("param 'session': a session folder is required");
    if (!fs::is_directory(session))
      throw std::runtime_error("param 'session': folder " + session.string() + " does not exist");
    if (stream.empty()) throw std::runtime_error("param 'stream': a stream name is required");
    const fs::path file = stream_path(session, stream);
    if (!fs::exists(file)) {
      std::string have;
      for (const auto& [n, s] : load_session_index(session).streams)
        have += (have.empty() ? "" : ", ") + n;
      throw std::runtime_error("param 'stream': session " + session.string() + " has no stream '" +
                               stream + "' (streams: " + (have.empty() ? "none" : have) + ")");
    }
    reader_ = std::make_unique<StreamReader>(file);
    if (!reader_->scan().header_ok)
      throw std::runtime_error(file.string() + " is not a cathflow stream file: " +
                               reader_->scan().problems.front().what);
  }

  bool generate(Context& ctx) override {
    if (loop_ && !ctx.is_live()) {
      ctx.warn("loop ignored: a batch run plays the stream once (loop needs --live)");
      loop_ = false;
    }
    for (std::uint64_t i = 0; i < batch_; ++i) {
      if (ctx.stop_requested()) return false;
      const StreamRecord* r = reader_->next();
      if (!r) {
        report_damage(ctx);
        if (total_ == 0 && !warned_) ctx.warn(reader_->file().string() + " has no records to play");
        if (!loop_ || pass_records_ == 0) return false;
        // Next pass: continue after the last message by one mean interval.
        const ScanResult& s = reader_->scan();
        const double span = static_cast<double>(*s.last_timestamp_ns - *s.first_timestamp_ns);
        const double gap = s.records > 1 ? span / static_cast<double>(s.records - 1) : 1e6;
        pass_offset_ns_ += (span + gap) / speed_;
        seq_offset_ += s.max_seq + 1;
        set_offset_ += s.max_set_id + 1;
        pass_records_ = 0;
        reader_->rewind();
        continue;
      }
      if (!first_ts_) first_ts_ = r->timestamp_ns;
      Message m;
      try {
        m = decode_payload(r->type, r->codec_version, r->payload);
      } catch (const std::exception& e) {
        throw std::runtime_error(reader_->file().string() + ", record at byte " +
                                 std::to_string(reader_->last_offset()) + ": " + e.what());
      }
      EmitMeta meta;
      const double rel = static_cast<double>(r->timestamp_ns - *first_ts_) / speed_;
      meta.timestamp_ns =
          *first_ts_ + static_cast<std::int64_t>(std::llround(rel + pass_offset_ns_));
      meta.seq = r->seq + seq_offset_;
      meta.set = r->set;
      if (meta.set.in_set()) meta.set.id += set_offset_;
      ++pass_records_;
      ++total_;
      ctx.emit(0, std::move(m), meta);
    }
    return true;
  }

  void finish(Context& ctx) override { report_damage(ctx); }

 private:
  void report_damage(Context& ctx) {
    const ScanResult& s = reader_->scan();
    if ((s.corrupt || s.torn_bytes) && !warned_) {
      warned_ = true;
      std::string w = reader_->file().string() + ": skipped " + std::to_string(s.corrupt) +
                      " damaged regions (" + std::to_string(s.skipped_bytes) + " bytes)";
      if (s.torn_bytes) w += " and a torn tail of " + std::to_string(s.torn_bytes) + " bytes";
      if (!s.problems.empty())
        w += "; first: at byte " + std::to_string(s.problems.front().offset) + ": " +
             s.problems.front().what;
      ctx.warn(w);
    }
  }

  std::unique_ptr<StreamReader> reader_;
  double speed_ = 1;
  bool loop_ = false, warned_ = false;
  std::uint64_t batch_ = 64;
  std::optional<std::int64_t> first_ts_;
  double pass_offset_ns_ = 0;
  std::uint64_t seq_offset_ = 0, set_offset_ = 0, pass_records_ = 0, total_ = 0;
};
CATHFLOW_REGISTER_NODE(Replayer);

}  // namespace
}  // namespace cathflow::io
