// nodes/devices/tracking_stream_node.cpp — devices.TrackingStream: time-stamped poses of tracked
// tools (X-ray table, C-arm) from a recorded file, CSV or JSON lines, or live from an OpenIGTLink
// server's TRANSFORM messages (igtl_client.hpp), as a Pose stream.
//
// CSV: a header row, then one pose per row:
//   time_s,tool,valid,r00,r01,r02,tx,r10,r11,r12,ty,r20,r21,r22,tz
// (the top three rows of the 4x4 tool-to-reference matrix, row-major, millimetres).
// JSON lines: one object per line, {"time_s": 1.25, "tool": "carm", "valid": true,
// "matrix": [16 numbers, row-major]} (12 numbers = the top three rows). Blank lines and lines
// starting with '#' are skipped. Rows must be in time order. Errors name file, line and field.
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <thread>

#include "core/graph/node.hpp"
#include "core/sys/format.hpp"
#include "core/types/geometry.hpp"
#include "nodes/devices/igtl_client.hpp"

namespace cathflow::devices {
namespace {

class TrackingStream final : public Node {
 public:
  static NodeDecl declare() {
    return NodeDecl(
               "devices.TrackingStream",
               "Plays recorded tracking data: one Pose per row of a CSV file (header time_s,tool,"
               "valid,r00,r01,r02,tx,r10,r11,r12,ty,r20,r21,r22,tz) or a JSON-lines file "
               "({\"time_s\", \"tool\", \"valid\", \"matrix\": 16 or 12 numbers, row-major}); "
               "each pose maps the tool's frame (named by `tool`) to `reference_frame`, in mm. "
               "Rows must be in time order; the message timestamp is start_s + time_s. With "
               "source = openigtlink it is a TCP client of an OpenIGTLink server (a tracking "
               "system or a bridge such as PLUS) at host:port: each TRANSFORM message becomes a "
               "Pose of the tool its device name maps to (`devices`, e.g. "
               "\"TableToTracker=xray_table,CArmToTracker=carm\"; empty = the device name), "
               "stamped with the run clock on arrival (the sender's clock is another domain); "
               "other message types and devices not in the map are skipped. No TRANSFORM for "
               "`timeout_s`, or the connection lost: every tool seen so far gets a Pose with "
               "valid = false (stale, its last matrix) and a warning names the server; the "
               "client reconnects every `reconnect_s` and poses flow again when it is back. An "
               "unreachable server at the start is a warning too (the run waits for it). "
               "Endless unless `max_poses` is set: use it in a live run.")
        .output("poses", "Pose", "the poses, in time order")
        .param(ParamDecl::choice("source", "file", {"file", "openigtlink"},
                                 "a recorded file, or a live OpenIGTLink connection"))
        .param(ParamDecl::path("path", "", "the recording (.csv or .jsonl/.json)"))
        .param(ParamDecl::string("host", "localhost", "OpenIGTLink server host name or address"))
        .param(ParamDecl::integer("port", 18944, "OpenIGTLink server TCP port").range(1, 65535))
        .param(ParamDecl::string("devices", "",
                                 "OpenIGTLink device name -> tool name, comma-separated "
                                 "NAME=TOOL pairs (empty: every device, tool = device name)"))
        .param(ParamDecl::real("timeout_s", 0.5,
                               "OpenIGTLink: no TRANSFORM for this long -> stale poses, warning")
                   .range(0.01, 60)
                   .with_unit("s"))
        .param(ParamDecl::real("reconnect_s", 0.5, "OpenIGTLink: time between connection attempts")
                   .range(0.01, 60)
                   .with_unit("s"))
        .param(ParamDecl::integer("max_poses", 0,
                                  "OpenIGTLink: end the stream after this many valid poses (0 = "
                                  "endless; needs a live run)")
                   .range(0, 1e12))
        .param(ParamDecl::string("reference_frame", "tracker",
                                 "frame name the poses map into (Transform::to)"))
        .param(ParamDecl::string("tool", "", "only this tool's poses (empty = all)"))
        .param(ParamDecl::real("start_s", 0, "run-clock time of time_s = 0")
                   .range(-1e9, 1e9)
                   .with_unit("s"))
        .source();
  }

  void configure(const Params& p) override {
    reference_ = p.get_string("reference_frame");
    only_ = p.get_string("tool");
    if (p.get_enum("source") == "openigtlink") {
      configure_igtl(p);
      return;
    }
    const auto path = p.get_path("path");
    if (path.empty())
      throw std::runtime_error("param 'path': expected a tracking file, found an empty path");
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path.string() + ": expected a readable file, found none");
    const std::string& ref = reference_;
    const std::string& only = only_;
    const double start = p.get_float("start_s");
    const std::string ext = path.extension().string();
    const bool jsonl = ext == ".jsonl" || ext == ".json" || ext == ".ndjson";
    std::string line;
    long line_no = 0;
    bool header = !jsonl;
    double last_t = -1e300;
    auto where = [&](const std::string& field) {
      return path.string() + ":" + std::to_string(line_no) + ": " + field + ": ";
    };
    while (std::getline(in, line)) {
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      const auto first = line.find_first_not_of(" \t");
      if (first == std::string::npos || line[first] == '#') continue;
      Pose pose;
      double t = 0;
      std::vector<double> m;
      if (jsonl) {
        nlohmann::json j;
        try {
          j = nlohmann::json::parse(line);
        } catch (const std::exception& e) {
          throw std::runtime_error(where("line") + "expected a JSON object, found: " + e.what());
        }
        if (!j.is_object() || !j.contains("time_s") || !j["time_s"].is_number())
          throw std::runtime_error(
              where("time_s") + "expected a number, found " +
              (j.is_object() && j.contains("time_s") ? j["time_s"].dump() : "none"));
        t = j["time_s"].get<double>();
        pose.tool = j.value("tool", std::string());
        pose.valid = j.value("valid", true);
        if (!j.contains("matrix") || !j["matrix"].is_array())
          throw std::runtime_error(where("matrix") +
                                   "expected an array of 16 or 12 numbers, found " +
                                   (j.contains("matrix") ? j["matrix"].dump() : "none"));
        for (const auto& v : j["matrix"]) {
          if (!v.is_number())
            throw std::runtime_error(where("matrix") + "expected numbers, found " + v.dump());
          m.push_back(v.get<double>());
        }
        if (m.size() != 16 && m.size() != 12)
          throw std::runtime_error(where("matrix") + "expected 16 or 12 numbers, found " +
                                   std::to_string(m.size()));
      } else {
        std::vector<std::string> cols;
        std::stringstream ss(line);
        std::string c;
        while (std::getline(ss, c, ',')) cols.push_back(c);
        if (header) {
          if (cols.size() != 15 || cols[0] != "time_s")
            throw std::runtime_error(where("header") +
                                     "expected time_s,tool,valid,r00,r01,r02,tx,r10,r11,r12,ty,"
                                     "r20,r21,r22,tz, found '" +
                                     line + "'");
          header = false;
          continue;
        }
        if (cols.size() != 15)
          throw std::runtime_error(where("row") + "expected 15 columns, found " +
                                   std::to_string(cols.size()));
        auto num = [&](std::size_t i, const char* name) {
          double v = 0;
          const std::string& s = cols[i];
          auto [p2, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
          if (ec != std::errc() || p2 != s.data() + s.size() || !std::isfinite(v))
            throw std::runtime_error(where(std::string("column ") + name) +
                                     "expected a number, found '" + s + "'");
          return v;
        };
        t = num(0, "time_s");
        pose.tool = cols[1];
        if (cols[2] != "0" && cols[2] != "1" && cols[2] != "true" && cols[2] != "false")
          throw std::runtime_error(where("column valid") + "expected 0/1/true/false, found '" +
                                   cols[2] + "'");
        pose.valid = cols[2] == "1" || cols[2] == "true";
        static const char* names[12] = {"r00", "r01", "r02", "tx",  "r10", "r11",
                                        "r12", "ty",  "r20", "r21", "r22", "tz"};
        for (int i = 0; i < 12; ++i) m.push_back(num(3 + i, names[i]));
      }
      if (!(t >= last_t))
        throw std::runtime_error(where("time_s") + "expected times in order (>= " +
                                 std::to_string(last_t) + "), found " + std::to_string(t));
      last_t = t;
      if (!only.empty() && pose.tool != only) continue;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) pose.transform.matrix(r, c) = m[r * 4 + c];
      if (m.size() == 16)
        for (int c = 0; c < 4; ++c) pose.transform.matrix(3, c) = m[12 + c];
      pose.transform.from = pose.tool.empty() ? "tool" : pose.tool;
      pose.transform.to = ref;
      pose.timestamp_ns = static_cast<std::int64_t>(std::llround((start + t) * 1e9));
      poses_.push_back(std::move(pose));
    }
    if (header && !jsonl)
      throw std::runtime_error(path.string() + ": expected a CSV header row, found an empty file");
  }

  bool generate(Context& ctx) override {
    if (igtl_) return generate_igtl(ctx);
    if (next_ >= poses_.size()) return false;
    const Pose& p = poses_[next_];
    EmitMeta meta;
    meta.timestamp_ns = p.timestamp_ns;
    meta.seq = next_;
    ctx.emit("poses", std::make_shared<const Pose>(p), meta);
    ++next_;
    return next_ < poses_.size();
  }

  void interrupt() override { interrupted_ = true; }

 private:
  using clock = std::chrono::steady_clock;

  void configure_igtl(const Params& p) {
    const std::string host = p.get_string("host");
    if (host.empty())
      throw std::invalid_argument("param 'host': expected an OpenIGTLink server, found \"\"");
    igtl_.emplace(host, static_cast<int>(p.get_int("port")));
    timeout_s_ = p.get_float("timeout_s");
    reconnect_s_ = p.get_float("reconnect_s");
    max_poses_ = static_cast<std::uint64_t>(p.get_int("max_poses"));
    const std::string map = p.get_string("devices");
    std::stringstream ss(map);
    std::string item;
    while (std::getline(ss, item, ',')) {
      const auto a = item.find_first_not_of(" \t"), b = item.find_last_not_of(" \t");
      if (a == std::string::npos) continue;
      item = item.substr(a, b - a + 1);
      const auto eq = item.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
        throw std::invalid_argument(
            "param 'devices': expected NAME=TOOL pairs separated by "
            "commas, found '" +
            item + "' in '" + map + "'");
      device_map_[item.substr(0, eq)] = item.substr(eq + 1);
    }
  }

  // One call: waits (in short steps, so a stop is prompt) until a pose or a stale event.
  bool generate_igtl(Context& ctx) {
    if (max_poses_ == 0 && !ctx.is_live())
      throw std::runtime_error(
          "source = openigtlink with max_poses = 0 is endless: it needs a "
          "live run (`cathflow run --live`), or set max_poses");
    if (max_poses_ > 0 && valid_sent_ >= max_poses_) return false;
    while (!interrupted_ && !ctx.stop_requested()) {
      const auto now = clock::now();
      if (!igtl_->connected()) {
        if (now >= next_attempt_) {
          std::string err;
          if (igtl_->connect(200, err)) {
            ctx.info("connected to OpenIGTLink server " + igtl_->where());
            last_rx_ = clock::now();
            warned_unreachable_ = false;
          } else {
            next_attempt_ = clock::now() + std::chrono::duration_cast<clock::duration>(
                                               std::chrono::duration<double>(reconnect_s_));
            if (!warned_unreachable_) {
              ctx.warn("OpenIGTLink server " + igtl_->where() + " unreachable (" + err +
                       "); retrying every " + num(reconnect_s_) + " s");
              warned_unreachable_ = true;
            }
            if (go_stale(ctx)) return true;
          }
        }
        if (!igtl_->connected()) {
          // Real time even in simulated runs: the server lives on the wall clock.
          std::this_thread::sleep_for(std::chrono::milliseconds(10));
          continue;
        }
      }
      IgtlTransform t;
      std::string err;
      const auto st = igtl_->next(20, t, err);
      if (st == IgtlClient::Status::Closed) {
        ctx.warn("OpenIGTLink: " + err + "; poses stale, reconnecting every " + num(reconnect_s_) +
                 " s");
        next_attempt_ = clock::now();
        if (go_stale(ctx)) return true;
        continue;
      }
      if (st == IgtlClient::Status::Timeout) {
        if (clock::now() - last_rx_ > std::chrono::duration<double>(timeout_s_)) {
          if (!stale_) {
            ctx.warn("OpenIGTLink server " + igtl_->where() + ": no TRANSFORM for " +
                     num(timeout_s_) + " s; poses stale");
          }
          if (go_stale(ctx)) return true;
        }
        continue;
      }
      // A TRANSFORM.
      std::string tool = t.device;
      if (!device_map_.empty()) {
        auto it = device_map_.find(t.device);
        if (it == device_map_.end()) continue;
        tool = it->second;
      }
      if (!only_.empty() && tool != only_) continue;
      last_rx_ = clock::now();
      if (stale_) ctx.info("OpenIGTLink server " + igtl_->where() + ": poses again");
      stale_ = false;
      Pose pose;
      pose.tool = tool;
      pose.valid = true;
      pose.transform.matrix = t.matrix;
      pose.transform.from = tool;
      pose.transform.to = reference_;
      pose.timestamp_ns = ctx.now_ns();
      last_[tool] = pose;
      emit_pose(ctx, pose);
      ++valid_sent_;
      return max_poses_ == 0 || valid_sent_ < max_poses_;
    }
    return false;
  }

  // Marks every known tool stale once (Pose.valid = false with its last matrix).
  bool go_stale(Context& ctx) {
    if (stale_ || last_.empty()) {
      stale_ = true;
      return false;
    }
    stale_ = true;
    for (auto& [tool, pose] : last_) {
      Pose p = pose;
      p.valid = false;
      p.timestamp_ns = ctx.now_ns();
      emit_pose(ctx, p);
    }
    return true;
  }

  void emit_pose(Context& ctx, const Pose& p) {
    EmitMeta meta;
    meta.timestamp_ns = p.timestamp_ns;
    meta.seq = seq_++;
    ctx.emit("poses", std::make_shared<const Pose>(p), meta);
  }

  std::vector<Pose> poses_;
  std::size_t next_ = 0;
  std::string reference_, only_;
  // OpenIGTLink.
  std::optional<IgtlClient> igtl_;
  std::map<std::string, std::string> device_map_;
  std::map<std::string, Pose> last_;
  double timeout_s_ = 0.5, reconnect_s_ = 0.5;
  std::uint64_t max_poses_ = 0, valid_sent_ = 0, seq_ = 0;
  bool stale_ = false, warned_unreachable_ = false;
  clock::time_point last_rx_{}, next_attempt_{};
  std::atomic<bool> interrupted_{false};
};
CATHFLOW_REGISTER_NODE(TrackingStream);

}  // namespace
}  // namespace cathflow::devices
