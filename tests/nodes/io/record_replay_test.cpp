// io.Recorder and io.Replayer in graphs: a live simulated run recorded and replayed through the
// same processing reproduces its outputs message for message; speed factor; looping; damaged
// records skipped on replay; codec-less types and bad params refused with clear errors.
#include <signal.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <thread>

#include "core/graph/codec.hpp"
#include "core/graph/executor.hpp"
#include "core/nodes/basic_nodes.hpp"
#include "core/types/image.hpp"
#include "core/types/mesh.hpp"
#include "nodes/io/session.hpp"
#include "support/process.hpp"
#include "support/test_support.hpp"
#include "support/timing.hpp"

using namespace cathflow;
namespace fs = std::filesystem;

namespace {

/// A source of integers 0, 1, 2 ... (value i * mult + add) at a fixed period.
class RecTicker final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("rectest.Ticker", "test source: integers at a fixed period")
        .source()
        .output("out", "Int", "i * mult + add")
        .param(ParamDecl::integer("count", 10, "messages"))
        .param(ParamDecl::real("period_ms", 10, "period"))
        .param(ParamDecl::real("start_ms", 0, "first timestamp"))
        .param(ParamDecl::integer("mult", 1, "multiplier"))
        .param(ParamDecl::integer("add", 0, "offset"));
  }
  void configure(const Params& p) override {
    count_ = p.get_int("count");
    period_ = p.get_float("period_ms");
    start_ = p.get_float("start_ms");
    mult_ = p.get_int("mult");
    add_ = p.get_int("add");
  }
  bool generate(Context& ctx) override {
    if (i_ >= count_) return false;
    EmitMeta m;
    m.seq = static_cast<std::uint64_t>(i_);
    m.timestamp_ns = static_cast<std::int64_t>((start_ + period_ * static_cast<double>(i_)) * 1e6);
    ctx.emit("out", std::make_shared<const std::int64_t>(i_ * mult_ + add_), m);
    ++i_;
    return i_ < count_;
  }

 private:
  std::int64_t count_ = 0, i_ = 0, mult_ = 1, add_ = 0;
  double period_ = 10, start_ = 0;
};
CATHFLOW_REGISTER_NODE(RecTicker);

/// A source of small X-ray frames at ~30 frames/s whose pixels depend on the frame number.
class RecFrames final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("rectest.Frames", "test source: 8 x 6 X-ray frames at 33.3 ms")
        .source()
        .output("out", "XrayFrame", "frames")
        .param(ParamDecl::integer("count", 10, "frames"));
  }
  void configure(const Params& p) override { count_ = p.get_int("count"); }
  bool generate(Context& ctx) override {
    if (i_ >= count_) return false;
    auto f = std::make_shared<XrayFrame>();
    f->width = 8;
    f->height = 6;
    for (int k = 0; k < 48; ++k)
      f->pixels.push_back(static_cast<std::uint16_t>((i_ * 31 + k * 7) % 4096));
    f->frame_number = static_cast<std::uint64_t>(i_);
    f->timestamp_ns = static_cast<std::int64_t>(static_cast<double>(i_) * 33.333e6) + 2'000'000;
    EmitMeta m;
    m.seq = static_cast<std::uint64_t>(i_);
    m.timestamp_ns = f->timestamp_ns;
    ctx.emit("out", std::shared_ptr<const XrayFrame>(f), m);
    ++i_;
    return i_ < count_;
  }

 private:
  std::int64_t count_ = 0, i_ = 0;
};
CATHFLOW_REGISTER_NODE(RecFrames);

/// Processing whose output depends on timing: each frame with the newest ECG value held.
class RecFrameEcg final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("rectest.FrameEcg", "test: frame pixel sum with the latest ECG value")
        .input("frame", "XrayFrame", "frames")
        .input("ecg", "Int", "ECG values", InputPolicy::Latest)
        .output("out", "String", "description");
  }
  void process(Context& ctx) override {
    auto f = ctx.in<XrayFrame>("frame");
    std::uint64_t sum = 0;
    for (auto p : f->pixels) sum += p;
    const std::string ecg =
        ctx.has_input("ecg") ? std::to_string(*ctx.in<std::int64_t>("ecg")) : "none";
    ctx.emit("out",
             std::make_shared<const std::string>("frame " + std::to_string(f->frame_number) +
                                                 " sum " + std::to_string(sum) + " ecg " + ecg));
  }
};
CATHFLOW_REGISTER_NODE(RecFrameEcg);

/// A source of a type without a codec.
class RecMeshes final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl("rectest.Meshes", "test source: one empty mesh")
        .source()
        .output("out", "Mesh", "a mesh");
  }
  bool generate(Context& ctx) override {
    ctx.emit("out", std::make_shared<const Mesh>());
    return false;
  }
};
CATHFLOW_REGISTER_NODE(RecMeshes);

std::vector<std::string> sink_lines(Executor& ex, const char* sink) {
  std::vector<std::string> v;
  for (const auto& r : dynamic_cast<SinkNode*>(ex.node(sink))->records())
    v.push_back(std::to_string(r.seq) + "|" + std::to_string(r.timestamp_ns) + "|" + r.type + "|" +
                r.value);
  return v;
}

RunOptions simulated(double duration_s = 0) {
  RunOptions o;
  o.live = true;
  o.clock = ClockKind::Simulated;
  o.threads = 2;
  o.duration_s = duration_s;
  return o;
}

std::string describe(const RunResult& r) {
  std::string s = std::string(to_string(r.status)) + ": " + r.message;
  for (const auto& p : r.problems) s += "\n  " + p.message;
  for (const auto& n : r.nodes)
    if (!n.message.empty()) s += "\n  " + n.id + ": " + n.message;
  return s;
}

}  // namespace

TEST_CASE("replaying a recorded live run through the same processing reproduces its outputs",
          "[record]") {
  const fs::path dir = test::temp_dir("record_replay_same");
  const fs::path session = dir / "session";
  // Live (simulated clock) run: ECG at 100 Hz and frames at 30/s into timing-dependent processing;
  // both inputs and the output are recorded.
  Graph live;
  live.add_node("ecg", "rectest.Ticker",
                json{{"count", 200}, {"period_ms", 10.0}, {"start_ms", 0.5}, {"mult", 3}});
  live.add_node("frames", "rectest.Frames", json{{"count", 60}});
  live.add_node("proc", "rectest.FrameEcg");
  live.add_node("sink", "core.Sink", json{{"write", false}});
  live.add_node("rec_ecg", "io.Recorder", json{{"session", session.string()}, {"stream", "ecg"}});
  live.add_node("rec_frames", "io.Recorder",
                json{{"session", session.string()}, {"stream", "frames"}});
  live.add_node("rec_out", "io.Recorder",
                json{{"session", session.string()}, {"stream", "out"}, {"flush", "buffered"}});
  live.add_link("ecg.out", "proc.ecg");
  live.add_link("frames.out", "proc.frame");
  live.add_link("proc.out", "sink.in");
  live.add_link("ecg.out", "rec_ecg.in");
  live.add_link("frames.out", "rec_frames.in");
  live.add_link("proc.out", "rec_out.in");
  std::vector<std::string> live_out;
  {
    Executor ex(live, simulated());
    const RunResult r = ex.run();
    INFO(describe(r));
    REQUIRE(r.status == RunStatus::Ok);
    live_out = sink_lines(ex, "sink");
  }
  REQUIRE(live_out.size() == 60);
  REQUIRE(live_out[0] != live_out[1]);
  const io::SessionIndex idx = io::load_session_index(session);
  REQUIRE(idx.streams.at("ecg").records == 200);
  REQUIRE(idx.streams.at("frames").records == 60);
  REQUIRE(idx.streams.at("frames").types == std::vector<std::string>{"XrayFrame"});
  REQUIRE(idx.streams.at("out").records == 60);

  // Replay the recorded inputs through the same processing.
  auto replay_graph = [&](const fs::path& out_session) {
    Graph g;
    g.add_node("ecg", "io.Replayer", json{{"session", session.string()}, {"stream", "ecg"}});
    g.add_node("frames", "io.Replayer", json{{"session", session.string()}, {"stream", "frames"}});
    g.add_node("proc", "rectest.FrameEcg");
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_node("rec_out", "io.Recorder",
               json{{"session", out_session.string()}, {"stream", "out"}});
    g.add_link("ecg.out", "proc.ecg");
    g.add_link("frames.out", "proc.frame");
    g.add_link("proc.out", "sink.in");
    g.add_link("proc.out", "rec_out.in");
    return g;
  };
  for (int threads : {1, 2}) {
    INFO("threads " << threads);
    const fs::path again = dir / ("replayed" + std::to_string(threads));
    RunOptions o = simulated();
    o.threads = threads;
    Executor ex(replay_graph(again), o);
    const RunResult r = ex.run();
    INFO(describe(r));
    REQUIRE(r.status == RunStatus::Ok);
    REQUIRE(sink_lines(ex, "sink") == live_out);  // message for message: seq, time, value
    // The recorded outputs are the same records, byte for byte.
    std::vector<std::vector<std::uint8_t>> a, b;
    io::scan_stream_file(session / "out.cfstream",
                         [&](const io::StreamRecord& x, std::uint64_t) { a.push_back(x.payload); });
    io::scan_stream_file(again / "out.cfstream",
                         [&](const io::StreamRecord& x, std::uint64_t) { b.push_back(x.payload); });
    REQUIRE(a.size() == 60);
    REQUIRE(a == b);
  }
  // A batch (non-live) replay of the stream alone gives the recorded messages too.
  Graph g;
  g.add_node("out", "io.Replayer", json{{"session", session.string()}, {"stream", "out"}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("out.out", "sink.in");
  Executor ex(g);
  REQUIRE(ex.run().status == RunStatus::Ok);
  REQUIRE(sink_lines(ex, "sink") == live_out);
}

TEST_CASE("the replay speed factor rescales timestamps: 1 s at speed 4 plays in about 0.25 s",
          "[record]") {
  const fs::path dir = test::temp_dir("record_replay_speed");
  {
    auto s = io::SessionWriter::open(dir);
    s->open_stream("tick", io::OpenMode::New, io::FlushPolicy::Write);
    for (int i = 0; i <= 20; ++i) {  // 0 .. 1 s every 50 ms
      io::StreamRecord r;
      r.timestamp_ns = i * 50'000'000LL;
      r.seq = static_cast<std::uint64_t>(i);
      r.type = "Int";
      r.payload =
          encode_payload(make_message<std::int64_t>(std::make_shared<const std::int64_t>(i)));
      s->append("tick", r);
    }
    s->close_stream("tick");
    s->write_index();
  }
  for (double speed : {4.0, 1.0}) {
    INFO("speed " << speed);
    Graph g;
    g.add_node("rep", "io.Replayer",
               json{{"session", dir.string()}, {"stream", "tick"}, {"speed", speed}});
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("rep.out", "sink.in");
    RunOptions o;
    o.live = true;
    o.clock = ClockKind::Realtime;
    Executor ex(g, o);
    const auto t0 = std::chrono::steady_clock::now();
    const RunResult r = ex.run();
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    INFO(describe(r) << "\nplayed in " << secs << " s");
    REQUIRE(r.status == RunStatus::Ok);
    const auto recs = dynamic_cast<SinkNode*>(ex.node("sink"))->records();
    REQUIRE(recs.size() == 21);
    for (std::size_t i = 0; i < recs.size(); ++i)
      REQUIRE(recs[i].timestamp_ns ==
              static_cast<std::int64_t>(std::llround(static_cast<double>(i) * 50e6 / speed)));
    // Generous sanity bounds only (the machine is shared).
    REQUIRE(secs >= 0.95 / speed);
    CATHFLOW_REQUIRE_TIMING(secs < 1.0 / speed + 0.5);
  }
}

TEST_CASE("looping replays again with timestamps, sequences and sets continuing upwards",
          "[record]") {
  const fs::path dir = test::temp_dir("record_replay_loop");
  {
    auto s = io::SessionWriter::open(dir);
    s->open_stream("five", io::OpenMode::New, io::FlushPolicy::Write);
    for (int i = 0; i < 5; ++i) {  // 0, 100, ..., 400 ms, one set of 5
      io::StreamRecord r;
      r.timestamp_ns = i * 100'000'000LL;
      r.seq = static_cast<std::uint64_t>(i);
      r.set = SetInfo{1, i, 5};
      r.type = "Int";
      r.payload =
          encode_payload(make_message<std::int64_t>(std::make_shared<const std::int64_t>(10 + i)));
      s->append("five", r);
    }
    s->close_stream("five");
    s->write_index();
  }
  Graph g;
  g.add_node("rep", "io.Replayer",
             json{{"session", dir.string()}, {"stream", "five"}, {"loop", true}, {"speed", 2.0}});
  g.add_node("sink", "core.Sink", json{{"write", false}});
  g.add_link("rep.out", "sink.in");
  // At speed 2 a pass lasts 250 ms (4 gaps of 50 ms + one more gap): 0.72 s holds 15 messages.
  Executor ex(g, simulated(0.72));
  const RunResult r = ex.run();
  INFO(describe(r));
  REQUIRE(r.status == RunStatus::Ok);
  const auto recs = dynamic_cast<SinkNode*>(ex.node("sink"))->records();
  REQUIRE(recs.size() == 15);
  for (std::size_t i = 0; i < recs.size(); ++i) {
    INFO("message " << i);
    REQUIRE(recs[i].timestamp_ns == static_cast<std::int64_t>(i) * 50'000'000);
    REQUIRE(recs[i].seq == i);
    REQUIRE(recs[i].value == std::to_string(10 + i % 5));
    REQUIRE(recs[i].set_index == static_cast<std::int32_t>(i % 5));
  }
}

TEST_CASE(
    "replay skips damaged records with a warning; bad params and codec-less types are refused",
    "[record]") {
  const fs::path dir = test::temp_dir("record_replay_errors");
  SECTION("a damaged record is skipped and reported on the node") {
    {
      auto s = io::SessionWriter::open(dir);
      s->open_stream("d", io::OpenMode::New, io::FlushPolicy::Write);
      for (int i = 0; i < 10; ++i) {
        io::StreamRecord r;
        r.timestamp_ns = i;
        r.seq = static_cast<std::uint64_t>(i);
        r.type = "Int";
        r.payload =
            encode_payload(make_message<std::int64_t>(std::make_shared<const std::int64_t>(i)));
        s->append("d", r);
      }
      s->close_stream("d");
    }
    {
      std::fstream f(dir / "d.cfstream", std::ios::in | std::ios::out | std::ios::binary);
      f.seekp(16 + 3 * 63 + 50);  // inside record 3 (records are 63 bytes)
      f.put('\x5a');
    }
    Graph g;
    g.add_node("rep", "io.Replayer", json{{"session", dir.string()}, {"stream", "d"}});
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("rep.out", "sink.in");
    Executor ex(g);
    const RunResult r = ex.run();
    INFO(describe(r));
    REQUIRE(r.status == RunStatus::Ok);
    REQUIRE(r.node("sink")->messages_in == 9);
    REQUIRE_THAT(r.node("rep")->message,
                 Catch::Contains("skipped 1 damaged") && Catch::Contains("CRC"));
  }
  SECTION("a missing stream names the streams there") {
    {
      io::SessionWriter::open(dir)->open_stream("only", io::OpenMode::New, io::FlushPolicy::Write);
    }
    Graph g;
    g.add_node("rep", "io.Replayer", json{{"session", dir.string()}, {"stream", "nope"}});
    g.add_node("sink", "core.Sink", json{{"write", false}});
    g.add_link("rep.out", "sink.in");
    const RunResult r = run_graph(g);
    REQUIRE(r.status == RunStatus::Invalid);
    REQUIRE_THAT(r.message, Catch::Contains("no stream 'nope'") && Catch::Contains("only"));
  }
  SECTION("a type without a codec: at configure time when declared, else on the first message") {
    Graph g;
    g.add_node("m", "rectest.Meshes");
    g.add_node("rec", "io.Recorder",
               json{{"session", dir.string()}, {"stream", "m"}, {"type", "Mesh"}});
    g.add_link("m.out", "rec.in");
    RunResult r = run_graph(g);
    REQUIRE(r.status == RunStatus::Invalid);
    REQUIRE_THAT(r.message, Catch::Contains("'Mesh' has no payload codec"));
    g.set_param("rec", "type", "");
    r = run_graph(g);
    REQUIRE(r.status == RunStatus::Error);
    REQUIRE(r.failed_node == "rec");
    REQUIRE_THAT(r.message, Catch::Contains("'Mesh' has no payload codec"));
  }
  SECTION("an empty session param needs --out; with it the session is <out>/session") {
    Graph g;
    g.add_node("t", "rectest.Ticker", json{{"count", 3}});
    g.add_node("rec", "io.Recorder");
    g.add_link("t.out", "rec.in");
    RunResult r = run_graph(g);
    REQUIRE(r.status == RunStatus::Error);
    REQUIRE_THAT(r.message, Catch::Contains("--out"));
    RunOptions o;
    o.out_dir = dir / "out";
    r = run_graph(g, o);
    INFO(describe(r));
    REQUIRE(r.status == RunStatus::Ok);
    REQUIRE(io::load_session_index(dir / "out" / "session").streams.at("rec").records == 3);
    // Running again with mode `new` refuses to mix the runs; `append` recovers and adds.
    r = run_graph(g, o);
    REQUIRE(r.status == RunStatus::Error);
    REQUIRE_THAT(r.message, Catch::Contains("already has 3 records"));
    g.set_param("rec", "mode", "append");
    r = run_graph(g, o);
    REQUIRE(r.status == RunStatus::Ok);
    REQUIRE_THAT(r.node("rec")->message, Catch::Contains("recovered 3 records"));
    REQUIRE(io::load_session_index(dir / "out" / "session").streams.at("rec").records == 6);
  }
}

TEST_CASE("cathflow run --live stopped by SIGINT leaves a complete session and index", "[record]") {
  const fs::path dir = test::temp_dir("record_cli_sigint");
  const fs::path graph = dir / "record.json";
  std::ofstream(graph) << R"({"format": "cathflow-graph", "version": 1,
    "nodes": [{"id": "src", "type": "core.Counter", "params": {"count": 1000000000, "batch": 64}},
              {"id": "rec", "type": "io.Recorder", "params": {"session": "session", "stream": "ints"}}],
    "links": [{"from": "src.out", "to": "rec.in"}]})";
  test::Child c = test::start_cli(
      {"run", graph.string(), "--live", "--realtime", "--report", (dir / "report.json").string()});
  REQUIRE(test::wait_until_blocks_signal(c.pid, SIGINT));  // the run has started
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  REQUIRE(::kill(c.pid, SIGINT) == 0);
  const test::ChildResult sig = test::wait_cli(c, 60);
  INFO(sig.output);
  REQUIRE(sig.exit_code == 0);
  const json rep = json::parse(test::read_text(dir / "report.json"));
  REQUIRE(rep["status"] == "stopped");
  const std::uint64_t received = rep["nodes"]["rec"]["messages_in"].get<std::uint64_t>();
  REQUIRE(received > 0);
  // The session is next to the graph; its index was written at the clean stop and matches the
  // stream file, which holds every message the recorder received, intact.
  int rebuilt = -2;
  const io::SessionIndex idx = io::load_session_index(dir / "session", &rebuilt);
  REQUIRE(rebuilt == 0);
  REQUIRE(idx.streams.at("ints").records == received);
  const io::ScanResult s = io::scan_stream_file(dir / "session" / "ints.cfstream");
  REQUIRE(s.records == received);
  REQUIRE(s.corrupt == 0);
  REQUIRE(s.torn_bytes == 0);
}
